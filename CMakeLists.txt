# hp6glue: the C++ core library (hp6glue::core) and, for the Python wheel, the extension hp6glue._core.
cmake_minimum_required(VERSION 3.18)

# One version for C++ and Python: read it from the package's __init__.py.
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/python/hp6glue/__init__.py" _hp6glue_version_line
     REGEX "^__version__ = \"[0-9]+\\.[0-9]+\\.[0-9]+\"")
string(REGEX MATCH "[0-9]+\\.[0-9]+\\.[0-9]+" HP6GLUE_VERSION "${_hp6glue_version_line}")
project(hp6glue VERSION ${HP6GLUE_VERSION} LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(HP6GLUE_BUILD_PYTHON "Build the pybind11 extension hp6glue._core" OFF)
option(HP6GLUE_BUILD_TESTS "Build the C++ unit tests and the consumer test" ${PROJECT_IS_TOP_LEVEL})
option(HP6GLUE_INSTALL_DEV "Install headers, library and CMake package files" ON)
option(BUILD_SHARED_LIBS "Build hp6glue::core as a shared library" ON)
# Line coverage of cpp/src (gcov): only the ctest tree of tools/dev.sh test turns it on, never the wheel.
option(HP6GLUE_COVERAGE "Build hp6glue::core with --coverage (gcov line counts of cpp/src)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/third_party/cmake")
include(Hp6glueDependencies)

add_subdirectory(cpp)

if(HP6GLUE_BUILD_PYTHON)
  add_subdirectory(cpp/bindings)
endif()

if(HP6GLUE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()
