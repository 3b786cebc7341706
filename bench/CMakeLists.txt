# Benchmarks (Google Benchmark): results go to docs/benchmarks.md with the command and machine.
find_package(benchmark REQUIRED)

add_executable(bench_hwsim bench_hwsim.cpp)
target_link_libraries(bench_hwsim PRIVATE blurmatch::hw_sim benchmark::benchmark)
set_target_properties(bench_hwsim PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
