# blurmatch rig defaults (compiled into the binary; `blurmatch config show rig`).
# A user's rig file overrides these key by key. The rig's camera section takes the
# camera defaults (`blurmatch config show camera`) and overrides them key by key,
# e.g. `camera: {exposure_us: 500}`. In a rig the trigger below drives the camera.
camera:
  trigger:
    mode: on
trigger:
  # gpiod: pulses a GPIO line (libgpiod); sim: the simulated trigger; none: no trigger output.
  backend: sim
  # GPIO chip: a path such as /dev/gpiochip0, or a chip name or label.
  chip: /dev/gpiochip0
  # Output line offset on the chip.
  line: 17
  # Pulse rate [0.1, 1000] Hz and pulse width [1, 1000000] us (shorter than the period).
  rate_hz: 30
  pulse_width_us: 100
  # Optional input line offset where the camera's exposure-active (strobe) output is read back; ~ for none.
  strobe_line: ~
  # On a rig of several cameras (cameras:), the device ID of the one whose strobe output is wired
  # to strobe_line: its pulses are given to that camera's frames only. "" for a rig of one camera.
  strobe_camera: ""
marker:
  # The printed side of the black body in metres (`blurmatch marker --size-mm`), and its ID 0..255.
  size_m: 0.1
  id: 0
output:
  # Where sessions are written.
  directory: sessions
  # zlib level 0..9 of the frame PNGs.
  png_compression: 1
