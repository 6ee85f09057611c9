# C++ unit tests (GoogleTest from Debian) and the consumer test against an installed copy.
find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB HP6GLUE_TEST_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
add_executable(hp6glue_tests ${HP6GLUE_TEST_SOURCES})
target_link_libraries(hp6glue_tests PRIVATE hp6glue::core GTest::gtest GTest::gtest_main)
target_compile_definitions(hp6glue_tests PRIVATE
  HP6GLUE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  HP6GLUE_DATA_DIR="${PROJECT_SOURCE_DIR}/python/hp6glue/data")
gtest_discover_tests(hp6glue_tests DISCOVERY_TIMEOUT 60)

# Install the library into a scratch prefix, then configure, build and run examples/cpp-consumer
# against it with find_package(hp6glue CONFIG REQUIRED), as another cell program would.
add_test(NAME cpp_consumer
  COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${PROJECT_BINARY_DIR}
    -DPREFIX=${CMAKE_CURRENT_BINARY_DIR}/consumer/prefix
    -DCONSUMER_SRC=${PROJECT_SOURCE_DIR}/examples/cpp-consumer
    -DCONSUMER_BUILD=${CMAKE_CURRENT_BINARY_DIR}/consumer/build
    -DGENERATOR=${CMAKE_GENERATOR}
    -DMAKE_PROGRAM=${CMAKE_MAKE_PROGRAM}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer_test.cmake)
