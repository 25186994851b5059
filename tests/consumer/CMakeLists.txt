# A user's project: finds the installed drtr package and builds against its targets.
cmake_minimum_required(VERSION 3.16)
project(drtr_consumer LANGUAGES CXX)

find_package(drtr 0.1 REQUIRED)

add_executable(drtr_consumer main.cpp)
target_link_libraries(drtr_consumer PRIVATE drtr::drtr)
