# The marker of docs/marker.md (the contract): its geometry and ID code, and the printer (PNG, SVG).
blurmatch_add_library(marker
  SOURCES marker_spec.cpp printer.cpp
  PUBLIC_DEPS blurmatch::config opencv_core)
