# No sources yet: the library arrives with its issue. Declared so that the link graph is fixed.
add_library(blurmatch_hw_sim INTERFACE)
add_library(blurmatch::hw_sim ALIAS blurmatch_hw_sim)
target_link_libraries(blurmatch_hw_sim INTERFACE blurmatch::config)
