cmake_minimum_required(VERSION 3.25)
project(blurmatch VERSION 0.1.0 LANGUAGES C CXX)

# blurmatch: blur-aware marker estimation and compositing for GigE camera rigs.
# One library per folder, explicit link dependencies (see docs/architecture.md):
#
#   config      Status/Expected, logging, YAML config, PNG and atomic file I/O (lowest layer)
#   marker      the marker of docs/marker.md: geometry, ID code, printer
#   session     the session folder of docs/session-format.md: reader, writer
#   estimation  detection, edge fits, PSF, pose, diagnosis   (never acquisition or render)
#   hw_sim      the simulated rig: brute-force renderer, scenes (never estimation)
#   wire        the simulated GPIO wire's format (header only; acquisition/sim and hw_sim/camera)
#   acquisition cameras (Aravis) and triggers (libgpiod)  the only code with arv.h / gpiod.h
#   render      GLFW/OpenGL compositing                    the only code with GL
#   apps        the `blurmatch` command line, thin verbs

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(BLURMATCH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BLURMATCH_FUZZ "Build the libFuzzer harnesses of fuzz/ (clang; implies BLURMATCH_SANITIZE)" OFF)
if(BLURMATCH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "BLURMATCH_FUZZ needs clang (CC=clang CXX=clang++; scripts/fuzz.sh does it)")
  endif()
  set(BLURMATCH_SANITIZE ON CACHE BOOL "" FORCE)
  # Coverage for libFuzzer in every library; the harnesses link its main.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
option(BLURMATCH_BUILD_TESTS "Build the tests" ON)
option(BLURMATCH_BUILD_BENCH "Build the benchmarks" ON)
option(BLURMATCH_PCH "Precompile the heavy third-party headers (CLI11, GoogleTest)" ON)
option(BLURMATCH_NATIVE
       "Build for this machine's processor (-march=native): faster fits, a binary that may not run on another machine"
       ON)

# No code here reads errno after a math function or traps on floating-point
# exceptions; without both guarantees GCC keeps a branch around each square root
# and will not vectorise the ESF's corner loops (estimation/edge_model.h).
# Neither changes a result (no reassociation).
add_compile_options(-fno-math-errno -fno-trapping-math)
# The rig builds blurmatch where it runs (scripts/bootstrap.sh): its vector
# units (AVX2 and wider on x86-64) then take the Jets' lanes and the ESF's
# corners several at a time. docs/benchmarks.md has what it gives. Not in the
# sanitizer build: there Eigen takes glibc's malloc as aligned (below), which
# holds for SSE2's 16 bytes, not for AVX-512's 64.
if(BLURMATCH_NATIVE AND NOT BLURMATCH_SANITIZE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native BLURMATCH_HAS_MARCH_NATIVE)
  if(BLURMATCH_HAS_MARCH_NATIVE)
    add_compile_options(-march=native)
    # GCC 12's AVX-512 intrinsics, through Eigen's packets, warn of an
    # uninitialised "__Y" inside avx512fintrin.h in every file that uses Eigen
    # (a false positive of the intrinsics' header, gone in GCC 13).
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
      include(CheckCXXSourceCompiles)
      set(CMAKE_REQUIRED_FLAGS -march=native)
      check_cxx_source_compiles("#ifndef __AVX512F__\n#error no AVX-512\n#endif\nint main() { return 0; }"
                                BLURMATCH_NATIVE_AVX512)
      unset(CMAKE_REQUIRED_FLAGS)
      if(BLURMATCH_NATIVE_AVX512)
        add_compile_options(-Wno-maybe-uninitialized)
      endif()
    endif()
  endif()
endif()

if(BLURMATCH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Eigen turns its aligned malloc into a hand-made one under ASan (__SANITIZE_ADDRESS__),
  # while Debian's libceres was built without: template instantiations of both kinds
  # then meet at link time and one frees what the other allocated. glibc's malloc is
  # aligned enough for Eigen here (16 bytes, SSE2: no -march=native in this build),
  # so keep the plain allocator in our code too.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

include(cmake/Blurmatch.cmake)

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco)
find_package(Ceres 2 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
pkg_check_modules(GPIOD REQUIRED IMPORTED_TARGET libgpiod)
find_package(glfw3 3.3 REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)

add_subdirectory(config)
add_subdirectory(marker)
add_subdirectory(session)
add_subdirectory(estimation)
add_subdirectory(hw_sim)
add_subdirectory(wire)
if(EXISTS ${PROJECT_SOURCE_DIR}/hw_sim/camera/CMakeLists.txt)
  # The simulated GigE Vision camera: hw_sim's renderer served through Aravis.
  add_subdirectory(hw_sim/camera)
endif()
add_subdirectory(acquisition)
add_subdirectory(render)
add_subdirectory(report)
add_subdirectory(batch)
add_subdirectory(apps)

# cmake --install: the executable, the headers a user's effect plugin includes
# (estimation/model/plugin.h and what it includes), and the CMake package
# (find_package(blurmatch) -> blurmatch::plugin; cmake/blurmatchConfig.cmake.in).
include(CMakePackageConfigHelpers)
install(TARGETS blurmatch RUNTIME DESTINATION bin)
install(FILES estimation/model/effect.h estimation/model/plugin.h DESTINATION include/blurmatch/estimation/model)
install(FILES config/effect_vocabulary.h config/status.h ${PROJECT_BINARY_DIR}/generated/config/version.h
        DESTINATION include/blurmatch/config)
# A plugin's Jets must have the layout of blurmatch's: the same vector ISA.
set(BLURMATCH_PLUGIN_COMPILE_OPTIONS "")
if(BLURMATCH_NATIVE AND BLURMATCH_HAS_MARCH_NATIVE AND NOT BLURMATCH_SANITIZE)
  set(BLURMATCH_PLUGIN_COMPILE_OPTIONS "-march=native")
endif()
set(BLURMATCH_PLUGIN_COMPILE_DEFINITIONS "")
if(BLURMATCH_SANITIZE)
  set(BLURMATCH_PLUGIN_COMPILE_DEFINITIONS "EIGEN_MALLOC_ALREADY_ALIGNED=1")
endif()
configure_file(cmake/blurmatchConfig.cmake.in ${PROJECT_BINARY_DIR}/package/blurmatchConfig.cmake @ONLY)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/package/blurmatchConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY ExactVersion)
install(FILES ${PROJECT_BINARY_DIR}/package/blurmatchConfig.cmake ${PROJECT_BINARY_DIR}/package/blurmatchConfigVersion.cmake
        DESTINATION lib/cmake/blurmatch)

if(BLURMATCH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(BLURMATCH_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(BLURMATCH_FUZZ)
  add_subdirectory(fuzz)
endif()
