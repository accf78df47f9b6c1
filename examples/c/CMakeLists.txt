# Builds examples/c/example.c against an installed m2d (find_package), as an embedder would.
cmake_minimum_required(VERSION 3.22)
project(m2d_c_example C)
find_package(m2d 0.1 REQUIRED)
add_executable(m2d_c_example example.c)
target_link_libraries(m2d_c_example PRIVATE m2d::m2d)
