# libFuzzer harnesses for every reader of outside input. Built only in
# a clang tree with BLURMATCH_FUZZ=ON (scripts/fuzz.sh makes build-fuzz/): the
# libraries get coverage instrumentation and ASan + UBSan, each harness links
# libFuzzer's main. Seed corpora are in fuzz/corpus/<harness>/.
set(BLURMATCH_FUZZ_HARNESSES session png config scene obj calibration camera_model diagnosis rig_index json_structure
    batch_manifest)
# What each harness links (the others: all the readers' libraries). A harness of
# config/ alone builds without the rest of the tree.
set(BLURMATCH_FUZZ_LIBS_json_structure blurmatch::config)
set(BLURMATCH_FUZZ_LIBS_rig_index blurmatch::config blurmatch::session)
set(BLURMATCH_FUZZ_LIBS_obj blurmatch::config blurmatch::render)
set(BLURMATCH_FUZZ_LIBS_batch_manifest blurmatch::config blurmatch::session blurmatch::batch blurmatch::hw_sim)
foreach(name ${BLURMATCH_FUZZ_HARNESSES})
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  if(DEFINED BLURMATCH_FUZZ_LIBS_${name})
    target_link_libraries(fuzz_${name} PRIVATE ${BLURMATCH_FUZZ_LIBS_${name}})
  else()
    target_link_libraries(fuzz_${name} PRIVATE blurmatch::config blurmatch::session blurmatch::hw_sim
                                               blurmatch::render blurmatch::acquisition)
  endif()
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
endforeach()
