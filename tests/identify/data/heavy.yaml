# A deliberately different vehicle for tests: slower than PX4 SIH and 15 % short in steady
# state (think a heavier airframe on the same autopilot). Not identified on anything.
profile: heavy
autopilot: px4
model: delay+shaping+fast+slow
response:
  delay: 0.1
  shaping_tau: 0.05
  fast_tau: 0.6
  fast_gain: 0.55
  slow_tau: 8.0
  slow_gain: 0.3
  ff_gain: 0.8
  accel_max: 3.0
  z_tau: 0.3
  z_gain: 0.95
