# A C++ program of another cell that uses hp6glue through its installed CMake package.
cmake_minimum_required(VERSION 3.18)
project(hp6glue_consumer LANGUAGES CXX)
find_package(hp6glue 0.1 CONFIG REQUIRED)
add_executable(hp6glue_consumer main.cpp)
target_link_libraries(hp6glue_consumer PRIVATE hp6glue::core)
