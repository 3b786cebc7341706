# acquisition: cameras and triggers. aravis/ is the only code that includes arv.h,
# gpio/ the only code that includes gpiod.h; both are private to this library.
# sim/ is the simulated trigger line (a UDP wire to hw_sim/camera, in wire/'s format).
blurmatch_add_library(acquisition
  SOURCES
    camera.cpp trigger.cpp trigger_fanout.cpp pulse_trigger.cpp trigger_matcher.cpp strobe_matcher.cpp capture.cpp calibration.cpp
    aravis/discovery.cpp aravis/aravis_camera.cpp aravis/feature_setter.cpp aravis/gvcp_probe.cpp
    gpio/gpio_probe.cpp gpio/gpiod_trigger.cpp
    sim/sim_trigger.cpp
  PUBLIC_DEPS blurmatch::config blurmatch::session opencv_core nlohmann_json::nlohmann_json
  PRIVATE_DEPS blurmatch::wire PkgConfig::ARAVIS PkgConfig::GPIOD yaml-cpp Threads::Threads)
