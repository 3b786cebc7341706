# No sources yet: the library arrives with its issue. Declared so that the link graph is fixed.
add_library(blurmatch_estimation INTERFACE)
add_library(blurmatch::estimation ALIAS blurmatch_estimation)
target_link_libraries(blurmatch_estimation INTERFACE blurmatch::config)
