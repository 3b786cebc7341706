# The presentation of a diagnosis: its JSON and its HTML report, read from the
# DiagnoseResult that estimation/ computes.
blurmatch_add_library(report
  SOURCES diagnosis_json.cpp diagnosis_html.cpp
  PUBLIC_DEPS blurmatch::config blurmatch::estimation nlohmann_json::nlohmann_json)
target_compile_options(blurmatch_report PRIVATE -Wno-deprecated-enum-enum-conversion)
