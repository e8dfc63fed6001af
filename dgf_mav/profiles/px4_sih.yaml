# Velocity response of px4_sih (px4): see docs/response-model.md.
# Written by `dgf-mav identify`; only the `response` block is read as the model.
profile: px4_sih
autopilot: px4
model: delay+pid+drag
response:
  delay: 0.0241
  ff_gain: 1.1309
  accel_max: 5.0
  z_tau: 0.1693
  z_gain: 1.0349
  loop_p: 2.1165
  loop_i: 0.4355
  loop_d: 0.2
  drag: 0.8896
  thrust_tau: 0.1314
fit:
  rms_ms: 0.0976
  rms_2ms_steps_ms: 0.1007
  rms_vertical_ms: 0.0425
  samples: 77017
steps_2ms:
  t63_s: 1.02
  t90_s: 8.704
  reached_ms: 1.867
  stop_s: 6.768
  steps: 12
source:
  autopilot: px4
  script: identify
  date: '2026-12-22'
  vehicle: PX4-Autopilot main 2025-08-18 (a70a5583931d), px4_sitl_default, SIH quadx,
    hovering at 10 m, LOCAL_POSITION_NED at 50 Hz; three instances at --speedup 3,
    scripts staggered by 20 s
  command: dgf-mav identify udpin://0.0.0.0:14540-14542 --time-scale 3 --stagger 20
    --land, refitted with dgf-mav identify --from-record DIR --model loop (one fit
    over the three records)
  note: 'The loop model (docs/response-model.md): PX4''s velocity PID (MPC_XY_VEL_P/I/D_ACC,
    1.8/0.4/0.2 on this build) on SIH''s linear drag (SIH_KDV/SIH_MASS = 1/s), fitted
    jointly over three staggered vehicles'' records of the standard script, loop_d
    held at PX4''s 0.2. Replaces the two-mode fits (delay 0.096, fast 0.681/0.137
    s, slow 0.293/6.87 s, ff 1.28, accel 1.78 for the mock; delay 0.049, fast 0.650/0.294
    s, slow 0.349/6.78 s, ff 0.774 for the predictor). Better on every part of the
    records (whole script 0.098 against 0.115 m/s; fly''s own follow segments 0.08-0.10
    against 0.14-0.19), and right in closed loop where the two modes were wrong: with
    the setpoint kept at the measured velocity PX4''s integrator does not charge,
    so the drag eats the feed-forward (real PX4 N=8 cruised at 1.0-1.5 m/s for 6 s
    with 0.3-0.5 m/s^2 asked and delivered 0.08).'
