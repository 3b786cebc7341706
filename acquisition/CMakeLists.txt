# acquisition: cameras and triggers. aravis/ is the only code that includes arv.h,
# gpio/ the only code that includes gpiod.h; both are private to this library.
blurmatch_add_library(acquisition
  SOURCES aravis/discovery.cpp gpio/gpio_probe.cpp
  PUBLIC_DEPS blurmatch::config
  PRIVATE_DEPS PkgConfig::ARAVIS PkgConfig::GPIOD)
