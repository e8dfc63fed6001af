# Velocity response of px4_sih (px4): see docs/response-model.md.
# Written by `dgf-mav identify`; only the `response` block is read as the model.
profile: px4_sih
autopilot: px4
model: delay+shaping+fast+slow
response:
  delay: 0.0491
  shaping_tau: 0.0511
  fast_tau: 0.2941
  fast_gain: 0.6498
  slow_tau: 6.7776
  slow_gain: 0.3486
  ff_gain: 0.7738
  accel_max: 5.0
  z_tau: 0.1249
  z_gain: 0.9904
fit:
  rms_ms: 0.1162
  rms_2ms_steps_ms: 0.1062
  rms_vertical_ms: 0.0414
  samples: 25771
steps_2ms:
  t63_s: 0.911
  t90_s: 7.355
  reached_ms: 1.897
  stop_s: 8.113
  steps: 4
source:
  autopilot: px4
  script: identify
  date: '2026-12-16'
  vehicle: PX4-Autopilot main 2025-08-18 (a70a5583931d), px4_sitl_default, SIH quadx, hovering at 10 m,
    LOCAL_POSITION_NED at 50 Hz
  note: 'accel_max is PX4''s MPC_ACC_HOR_MAX default (5 m/s^2): the script never reached it, so the fit
    left it unbounded (19.5). ff_gain refitted alone on 2026-12-22 over a record of the script with follow
    segments (fly''s own law): 1.14 from the open-loop ramps alone, 0.774 over the whole record (RMS 0.125
    -> 0.116 m/s; follow segments 0.196 -> 0.167). The fit figures above are on that record. Deliberately
    not the mock''s profile (mock_autopilot/profiles/px4_sih.yaml, a joint fit over three staggered vehicles,
    2026-12-22): that one imitates PX4 better open-loop (whole script 0.106-0.119 against 0.113-0.130
    m/s), but as the predictor''s model it flew real PX4 N=8 worse, twice (51.8 s with a wall contact
    by truth; 58.0 s), where this one flew 45.2-53.7 s. The predictor''s model is judged by the flights
    it gives, the mock''s by how closely it imitates the vehicle.'
