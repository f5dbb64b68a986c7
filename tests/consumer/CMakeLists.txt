# A tiny project that uses an installed elemental, as a user's would.
cmake_minimum_required(VERSION 3.25)
project(elemental_consumer LANGUAGES CXX)
find_package(elemental REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE elemental::physics)
