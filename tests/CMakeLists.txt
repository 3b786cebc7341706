# GoogleTest under CTest. One executable per test file; the folder gives the label:
#   tests/unit/*.cpp         label unit         (fast, no processes, no display)
#   tests/integration/*.cpp  label integration  (the blurmatch binary, servers on loopback, Xvfb, Chromium)
#   tests/hardware/*.cpp     label hardware     (a real rig; exits 77 = skipped where there is none)
find_package(GTest REQUIRED)
include(GoogleTest)

set(BLURMATCH_ALL_LIBS
  blurmatch::config blurmatch::marker blurmatch::session blurmatch::estimation
  blurmatch::hw_sim blurmatch::acquisition blurmatch::render blurmatch::report blurmatch::batch)
if(TARGET blurmatch::sim_camera)
  list(APPEND BLURMATCH_ALL_LIBS blurmatch::sim_camera)
endif()

add_library(blurmatch_test_support STATIC support/test_support.cpp)
target_include_directories(blurmatch_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(blurmatch_test_support PUBLIC GTest::gtest blurmatch::config)
target_compile_definitions(blurmatch_test_support PUBLIC
  BLURMATCH_BINARY="$<TARGET_FILE:blurmatch>"
  BLURMATCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  BLURMATCH_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
  BLURMATCH_BUILD_DIR="${PROJECT_BINARY_DIR}")

function(blurmatch_add_test_folder folder label)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/test_*.cpp)
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    set(target ${label}_${name})
    add_executable(${target} ${src})
    target_link_libraries(${target} PRIVATE ${BLURMATCH_ALL_LIBS} blurmatch_test_support GTest::gtest_main GTest::gmock)
    set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    # Every test executable has the same flags: GoogleTest and OpenCV's core are
    # parsed once, in the first one, and reused.
    if(BLURMATCH_PCH)
      get_property(pch_owner GLOBAL PROPERTY BLURMATCH_TEST_PCH_OWNER)
      if(pch_owner)
        target_precompile_headers(${target} REUSE_FROM ${pch_owner})
      else()
        target_precompile_headers(${target} PRIVATE <gtest/gtest.h> <gmock/gmock.h> <opencv2/core.hpp> <string> <vector>)
        set_property(GLOBAL PROPERTY BLURMATCH_TEST_PCH_OWNER ${target})
      endif()
    endif()
    if(label STREQUAL "hardware")
      # Whole executable: it exits 77 (skipped) with a message where there is no rig.
      add_test(NAME ${target} COMMAND ${target})
      set_tests_properties(${target} PROPERTIES LABELS hardware SKIP_RETURN_CODE 77)
    else()
      if(label STREQUAL "integration")
        add_dependencies(${target} blurmatch)
      endif()
      if(name STREQUAL "test_trigger_rate")
        # Rate tests hold 100 frames a second of 1024x768 through both cores:
        # they run alone, not beside another test's camera and encoder.
        gtest_discover_tests(${target} PROPERTIES LABELS ${label} RUN_SERIAL TRUE DISCOVERY_TIMEOUT 60)
      elseif(name STREQUAL "test_colour_capture")
        # Its tests share two loopback addresses (one stock fake camera, one of
        # ours): one at a time among themselves, beside the other files' tests.
        gtest_discover_tests(${target} PROPERTIES LABELS ${label} RESOURCE_LOCK colour_capture_cameras
                             DISCOVERY_TIMEOUT 60)
      else()
        gtest_discover_tests(${target} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
      endif()
    endif()
  endforeach()
endfunction()

blurmatch_add_test_folder(unit unit)
blurmatch_add_test_folder(integration integration)
blurmatch_add_test_folder(hardware hardware)
# Its reference is libaravis itself (the buffers as the camera delivered them).
# An independent PNG decoder (OpenCV's) checks what ours writes.
if(TARGET unit_test_colour_formats)
  target_link_libraries(unit_test_colour_formats PRIVATE opencv_imgcodecs)
endif()
if(TARGET integration_test_colour_capture)
  target_link_libraries(integration_test_colour_capture PRIVATE PkgConfig::ARAVIS)
endif()

# The live view's mailboxes are the executable's code (apps/, not a library):
# compiled into their test.
target_sources(unit_test_live_view PRIVATE ${PROJECT_SOURCE_DIR}/apps/live_view.cpp)
