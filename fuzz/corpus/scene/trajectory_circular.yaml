# A marker on a turntable arm circling in a plane parallel to the sensor; fixed defocus.
name: trajectory_circular
camera: {width: 640, height: 480, fx: 800.0}
marker: {size_m: 0.08, id: 99}
timing: {frame_period_us: 50000}
trajectory:
  kind: circular
  frame_count: 10
  exposure_us: 8000
  centre_m: [0.0, 0.0, 0.7]
  radius_m: 0.05
  angular_speed_radps: 6.0
  rvec: [3.1416, 0, 0]
  defocus_r_px: 1.2
