# libFuzzer harnesses for every reader of outside input (issue 20). Built only in
# a clang tree with BLURMATCH_FUZZ=ON (scripts/fuzz.sh makes build-fuzz/): the
# libraries get coverage instrumentation and ASan + UBSan, each harness links
# libFuzzer's main. Seed corpora are in fuzz/corpus/<harness>/.
set(BLURMATCH_FUZZ_HARNESSES session png config scene obj calibration camera_model diagnosis)
foreach(name ${BLURMATCH_FUZZ_HARNESSES})
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(fuzz_${name} PRIVATE blurmatch::config blurmatch::session blurmatch::hw_sim
                                             blurmatch::render blurmatch::acquisition)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()
