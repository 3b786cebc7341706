# A user's effect as a plugin (sensor_crosstalk.cpp; docs/tutorial-add-an-effect.md).
cmake_minimum_required(VERSION 3.25)
project(my_effect CXX)
find_package(blurmatch REQUIRED)
add_library(sensor_crosstalk MODULE sensor_crosstalk.cpp)
target_link_libraries(sensor_crosstalk PRIVATE blurmatch::plugin)
set_target_properties(sensor_crosstalk PROPERTIES PREFIX "")  # sensor_crosstalk.so
