# A downstream project: uses the installed vdbrecon package, nothing from the source tree.
cmake_minimum_required(VERSION 3.25)
project(vdbrecon_consumer CXX)
find_package(vdbrecon 0.1 REQUIRED)
add_executable(consumer main.cpp Scene.cpp)
target_link_libraries(consumer PRIVATE vdbrecon::engine)
