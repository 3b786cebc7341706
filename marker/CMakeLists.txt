blurmatch_add_library(marker
  SOURCES marker_spec.cpp
  PUBLIC_DEPS blurmatch::config)
