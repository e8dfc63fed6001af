# Velocity response of px4_sih (px4): see docs/response-model.md.
# Written by `dgf-mav identify`; only the `response` block is read as the model.
profile: px4_sih
autopilot: px4
model: delay+shaping+fast+slow
response:
  delay: 0.0964
  shaping_tau: 0.0
  fast_tau: 0.1373
  fast_gain: 0.681
  slow_tau: 6.8707
  slow_gain: 0.293
  ff_gain: 1.2845
  accel_max: 1.7803
  z_tau: 0.1006
  z_gain: 1.0264
fit:
  rms_ms: 0.1146
  rms_2ms_steps_ms: 0.1067
  rms_vertical_ms: 0.0438
  samples: 77017
steps_2ms:
  t63_s: 1.05
  t90_s: 8.75
  reached_ms: 1.867
  stop_s: 6.8
  steps: 12
source:
  autopilot: px4
  script: identify
  date: '2026-12-22'
  vehicle: PX4-Autopilot main 2025-08-18 (a70a5583931d), px4_sitl_default, SIH quadx, hovering at 10 m,
    LOCAL_POSITION_NED at 50 Hz; three instances at --speedup 3, scripts staggered by 20 s
  command: dgf-mav identify udpin://0.0.0.0:14540-14542 --time-scale 3 --stagger 20 --land (one fit over
    the three records)
  note: 'Replaces the 2026-12-16 one-vehicle fit (delay 0.049, fast 0.650 / 0.294 s, slow 0.349 / 6.78
    s, ff 0.774 refitted by hand, accel_max 5 set by hand). The SIH instances are clones with one sensor-noise
    sequence, so one vehicle''s fit carried its estimator''s wander; staggered and fitted jointly, the
    fit is better on every record: whole script 0.113-0.130 -> 0.106-0.119 m/s, follow segments (fly''s
    own law) 0.173-0.188 -> 0.141-0.155, twelve short-script records 0.125 -> 0.120. accel_max 1.78 m/s^2
    is fitted, not PX4''s MPC_ACC_HOR_MAX: on 1 and 2 m/s steps PX4''s rise is rate-limited like that
    (0.2 m/s at 0.2 s, 0.83 at 0.5 s); larger steps were not flown. Mean of 24 staggered 2 m/s step traces:
    63 % at 0.93-1.03 s, 1.84-1.86 m/s reached, stop (< 0.2 m/s) 6.0-7.45 s; one vehicle''s stop wandered
    5.8 s to never; steps_2ms is the mean step of the three records (identify''s joint profile).'
