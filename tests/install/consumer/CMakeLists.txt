# A project outside boldcast's tree that uses the installed package.
cmake_minimum_required(VERSION 3.20)
project(boldcast_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(boldcast 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE boldcast::formats)
