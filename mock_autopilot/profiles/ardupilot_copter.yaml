# Velocity response of ardupilot_copter (ardupilot): see docs/response-model.md.
# Written by `dgf-mav identify`; only the `response` block is read as the model.
profile: ardupilot_copter
autopilot: ardupilot
model: delay+shaping+fast+slow
response:
  delay: 0.3319
  shaping_tau: 0.0011
  fast_tau: 0.4924
  fast_gain: 1.1895
  slow_tau: 0.9272
  slow_gain: -0.189
  ff_gain: 1.6322
  accel_max: 2.8148
  z_tau: 0.3405
  z_gain: 1.0045
fit:
  rms_ms: 0.0411
  rms_2ms_steps_ms: 0.0333
  rms_vertical_ms: 0.012
  samples: 20991
steps_2ms:
  t63_s: 0.862
  t90_s: 1.352
  reached_ms: 2.002
  stop_s: 1.39
  steps: 4
source:
  autopilot: ardupilot
  script: identify
  date: '2026-12-16'
  vehicle: ArduCopter V4.7.0-dev (2598e9d4b2e7), SITL + frame, autotest defaults,
    hovering at 10 m, LOCAL_POSITION_NED at 50 Hz
