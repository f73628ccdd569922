# A downstream project: finds the installed dapcf package and links one layer.
cmake_minimum_required(VERSION 3.20)
set(CMAKE_POLICY_VERSION_MINIMUM 3.5 CACHE STRING "")
project(dapcf_downstream LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(dapcf 0.1 REQUIRED)
add_executable(downstream main.cpp)
target_link_libraries(downstream PRIVATE dapcf::model)
