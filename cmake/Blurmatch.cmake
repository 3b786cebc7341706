# blurmatch_add_library(NAME SOURCES ... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# One static library per top-level folder, named blurmatch_<NAME>, aliased blurmatch::<NAME>.
# Includes are rooted at the repository: #include "config/status.h".
# blurmatch_add_library(NAME HEADERS ... [PUBLIC_DEPS ...]): a header library (INTERFACE).
function(blurmatch_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;HEADERS;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT ARG_SOURCES)
    add_library(blurmatch_${name} INTERFACE ${ARG_HEADERS})
    add_library(blurmatch::${name} ALIAS blurmatch_${name})
    target_include_directories(blurmatch_${name} INTERFACE ${PROJECT_SOURCE_DIR})
    target_link_libraries(blurmatch_${name} INTERFACE ${ARG_PUBLIC_DEPS})
    return()
  endif()
  add_library(blurmatch_${name} STATIC ${ARG_SOURCES})
  add_library(blurmatch::${name} ALIAS blurmatch_${name})
  target_include_directories(blurmatch_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(blurmatch_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(blurmatch_${name} PRIVATE -Wall -Wextra -Wpedantic)
  # A few sources to a translation unit: the libraries' heavy headers (OpenCV,
  # Ceres, Eigen, nlohmann/json) are parsed once per batch. Names in a file's
  # anonymous namespace must be unique within its library.
  set_target_properties(blurmatch_${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 4)
endfunction()

# blurmatch_embed_text(OUT_CPP SYMBOL FILE): compiles FILE's bytes into a C++ source
# defining `extern const std::string_view SYMBOL;` (embedded default configs, scenes).
function(blurmatch_embed_text out_var symbol file)
  set(out ${CMAKE_CURRENT_BINARY_DIR}/embed_${symbol}.cpp)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -DIN=${file} -DOUT=${out} -DSYMBOL=${symbol}
            -P ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
    DEPENDS ${file} ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
    COMMENT "Embedding ${file}")
  set(${out_var} ${out} PARENT_SCOPE)
endfunction()
