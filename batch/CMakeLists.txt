blurmatch_add_library(batch
  SOURCES sha256.cpp manifest.cpp item.cpp process.cpp summary.cpp report_html.cpp
  PUBLIC_DEPS blurmatch::config blurmatch::session nlohmann_json::nlohmann_json
  PRIVATE_DEPS yaml-cpp)
