# The C++ core library: src/<name>.cpp implements include/hp6glue/<name>.hpp, one .cpp per header
# (error.hpp is header-only). Where one header's code has separate algorithm steps, each step is a file
# named after it: kinematics.hpp -> ik_hp6, path_ik, pulses; collision.hpp -> collision_geometry.
# Private headers shared by a header's files stay in src/. tests/python/test_architecture.py checks this.
# Sources are globbed (CONFIGURE_DEPENDS) so that each stage adds files without editing this list.
file(GLOB HP6GLUE_CORE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
file(GLOB HP6GLUE_CORE_HEADERS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/include/hp6glue/*.hpp")

add_library(hp6glue_core ${HP6GLUE_CORE_SOURCES} ${HP6GLUE_CORE_HEADERS})
add_library(hp6glue::core ALIAS hp6glue_core)
set_target_properties(hp6glue_core PROPERTIES
  EXPORT_NAME core
  OUTPUT_NAME hp6glue
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
  CXX_VISIBILITY_PRESET default)
target_compile_features(hp6glue_core PUBLIC cxx_std_17)
target_include_directories(hp6glue_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# src/ too: Highway's foreach_target.h re-includes ik_hp6_simd.cpp by name, once per instruction set.
target_include_directories(hp6glue_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# Public headers use Eigen only; KDL, urdfdom, FCL and assimp stay behind the library.
target_link_libraries(hp6glue_core
  PUBLIC Eigen3::Eigen
  PRIVATE orocos_kdl::orocos_kdl hp6glue_deps::urdfdom hp6glue_deps::fcl hp6glue_deps::assimp)
# Google Highway as headers only (ik_hp6_simd.cpp checks the CPU itself): no libhwy at run time.
target_include_directories(hp6glue_core SYSTEM PRIVATE $<TARGET_PROPERTY:hwy::hwy,INTERFACE_INCLUDE_DIRECTORIES>)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(hp6glue_core PRIVATE -Wall -Wextra -Wpedantic)
  # No fused multiply-add contraction: the SIMD IK lanes must round exactly as the scalar path does.
  target_compile_options(hp6glue_core PRIVATE -ffp-contract=off)
endif()
if(HP6GLUE_COVERAGE)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    message(FATAL_ERROR "HP6GLUE_COVERAGE: gcov line coverage needs GCC (found ${CMAKE_CXX_COMPILER_ID})")
  endif()
  # The library's own flags (Release) stay, so the ctest run takes about as long. Programs linked against
  # it in the build tree (the C++ tests; a static core) get libgcov through the link option.
  target_compile_options(hp6glue_core PRIVATE --coverage)
  target_link_options(hp6glue_core PUBLIC $<BUILD_INTERFACE:--coverage>)
endif()

if(HP6GLUE_INSTALL_DEV)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  set(HP6GLUE_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/hp6glue")
  install(TARGETS hp6glue_core EXPORT hp6glueTargets COMPONENT dev
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
    INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(DIRECTORY include/hp6glue DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
  install(EXPORT hp6glueTargets NAMESPACE hp6glue:: DESTINATION ${HP6GLUE_CMAKE_DIR} COMPONENT dev)
  get_target_property(_hp6glue_type hp6glue_core TYPE)
  if(_hp6glue_type STREQUAL "STATIC_LIBRARY")
    set(HP6GLUE_STATIC ON)
  else()
    set(HP6GLUE_STATIC OFF)
  endif()
  configure_package_config_file(
    "${PROJECT_SOURCE_DIR}/third_party/cmake/hp6glueConfig.cmake.in"
    "${CMAKE_CURRENT_BINARY_DIR}/hp6glueConfig.cmake"
    INSTALL_DESTINATION ${HP6GLUE_CMAKE_DIR})
  write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/hp6glueConfigVersion.cmake"
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/hp6glueConfig.cmake"
                "${CMAKE_CURRENT_BINARY_DIR}/hp6glueConfigVersion.cmake"
          DESTINATION ${HP6GLUE_CMAKE_DIR} COMPONENT dev)
  if(HP6GLUE_STATIC)
    # A static core needs its private dependencies at the consumer's link step.
    install(FILES "${PROJECT_SOURCE_DIR}/third_party/cmake/Hp6glueDependencies.cmake"
                  "${PROJECT_SOURCE_DIR}/third_party/cmake/FindKDL.cmake"
            DESTINATION ${HP6GLUE_CMAKE_DIR} COMPONENT dev)
  endif()
endif()
