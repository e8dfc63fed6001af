# Velocity response of ardupilot_copter (ardupilot): see docs/response-model.md.
# Written by `dgf-mav identify`; only the `response` block is read as the model.
profile: ardupilot_copter
autopilot: ardupilot
model: delay+shaping+fast+slow
response:
  delay: 0.3505
  shaping_tau: 0.0
  fast_tau: 0.4558
  fast_gain: 1.0177
  slow_tau: 7.0552
  slow_gain: -0.0256
  ff_gain: 1.7888
  accel_max: 2.7789
  z_tau: 0.325
  z_gain: 1.0024
fit:
  rms_ms: 0.039
  rms_2ms_steps_ms: 0.0334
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
