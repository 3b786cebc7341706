# Benchmarks (Google Benchmark): results go to docs/benchmarks.md with the command and machine.
find_package(benchmark REQUIRED)
# Their main(): freed memory kept as in blurmatch, then Google Benchmark's.
add_library(blurmatch_benchmark_main STATIC benchmark_main.cpp)
target_link_libraries(blurmatch_benchmark_main PUBLIC blurmatch::config blurmatch::estimation benchmark::benchmark)

add_executable(bench_hwsim bench_hwsim.cpp)
target_link_libraries(bench_hwsim PRIVATE blurmatch::hw_sim blurmatch_benchmark_main)
set_target_properties(bench_hwsim PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# The estimation benchmarks (docs/benchmarks-estimation.md): plain programs that
# print markdown tables.
find_package(apriltag REQUIRED)
add_library(blurmatch_estimation_bench_support STATIC estimation_bench_support.cpp)
target_include_directories(blurmatch_estimation_bench_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(blurmatch_estimation_bench_support PUBLIC blurmatch::config blurmatch::hw_sim
                      blurmatch::session blurmatch::estimation)
add_executable(bench_fig6 fig6.cpp)
add_executable(bench_fig5 fig5.cpp)
add_executable(bench_estimation_timing timing.cpp)
target_link_libraries(bench_fig5 PRIVATE apriltag::apriltag opencv_aruco)
target_link_libraries(bench_estimation_timing PRIVATE opencv_aruco)
foreach(t bench_fig6 bench_fig5 bench_estimation_timing)
  target_link_libraries(${t} PRIVATE blurmatch_estimation_bench_support)
  target_compile_options(${t} PRIVATE -Wno-deprecated-enum-enum-conversion)
  set_target_properties(${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endforeach()

add_executable(bench_render bench_render.cpp)
target_link_libraries(bench_render PRIVATE blurmatch::render blurmatch_benchmark_main)
set_target_properties(bench_render PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

add_executable(bench_diagnose bench_diagnose.cpp)
target_link_libraries(bench_diagnose PRIVATE blurmatch::estimation blurmatch::hw_sim blurmatch_benchmark_main opencv_imgcodecs)
set_target_properties(bench_diagnose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# The diagnose loop's power over random cameras (docs/diagnose.md, "Power, measured"):
# it drives the blurmatch binary, so it is built after it.
add_executable(bench_sweep bench_sweep.cpp)
target_link_libraries(bench_sweep PRIVATE blurmatch_estimation_bench_support)
set_target_properties(bench_sweep PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_dependencies(bench_sweep blurmatch)
