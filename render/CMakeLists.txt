# No sources yet: the library arrives with its issue. Declared so that the link graph is fixed.
add_library(blurmatch_render INTERFACE)
add_library(blurmatch::render ALIAS blurmatch_render)
target_link_libraries(blurmatch_render INTERFACE blurmatch::config)
