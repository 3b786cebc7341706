# No sources yet: the library arrives with its issue. Declared so that the link graph is fixed.
add_library(blurmatch_acquisition INTERFACE)
add_library(blurmatch::acquisition ALIAS blurmatch_acquisition)
target_link_libraries(blurmatch_acquisition INTERFACE blurmatch::config)
