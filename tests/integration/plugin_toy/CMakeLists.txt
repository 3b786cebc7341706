# The toy effect's plugin, both sides in one file (vertical_crosstalk.cpp),
# built out of tree against an installed blurmatch.
cmake_minimum_required(VERSION 3.25)
project(toy_effect CXX)
find_package(blurmatch REQUIRED)
add_library(vertical_crosstalk MODULE vertical_crosstalk.cpp)
target_link_libraries(vertical_crosstalk PRIVATE blurmatch::plugin)
set_target_properties(vertical_crosstalk PROPERTIES PREFIX "")  # vertical_crosstalk.so
