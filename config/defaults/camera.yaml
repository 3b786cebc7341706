# blurmatch camera defaults (compiled into the binary; `blurmatch config show camera`).
# A user's camera file overrides these key by key.

# Which camera: a GenICam device id as Aravis lists it ("Vendor-Model-Serial"),
# or empty for the first camera found (the simulated camera when no real one is there).
device_id: ""
# Mono8 | Mono10 | Mono12 | Mono16, or colour (recorded raw; estimation refuses it in this build):
# BayerRG8 | BayerGR8 | BayerGB8 | BayerBG8 (and 10, 12, 16: BayerRG12, ...) | RGB8
pixel_format: Mono8
# Region of interest on the sensor, pixels.
width: 1024
height: 768
offset_x: 0
offset_y: 0
# Exposure time in microseconds [1, 10000000] and analog gain in dB [0, 48].
exposure_us: 2000
gain_db: 0
# Free-run frame rate [0.1, 1000] Hz; a hardware trigger sets the rate instead (rig.trigger.rate_hz).
frame_rate_hz: 30
# GigE Vision stream packet size in bytes [576, 9000]; 0 lets Aravis negotiate it.
packet_size: 0
# Intrinsics: an OpenCV calibration YAML or a ROS camera_info file; empty for none.
# A relative path is taken relative to the file that names it.
calibration: ""
trigger:
  # on: one frame per trigger pulse; off: free run at frame_rate_hz.
  mode: off
  # Line0 .. Line7 | Software
  source: Line1
  # RisingEdge | FallingEdge
  activation: RisingEdge
