# The paper's N = 8 scenario with the wall 120 m out instead of 50 m, so that the decision
# distance D has room to matter: `dgf-mav sweep missions/two_holes_far.yaml --decision-distance
# 10,20,30,40,60,80 --seeds 0-4` reproduces the trend of the paper's Fig. 5.
name: two_holes_far
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicle: {width: 2.0}
swarm:
  count: 8
  altitude: 10.0
  spawn: {center: [0.0, 0.0], radius: null, min_spacing: 2.5, seed: 0}
vehicles: []
walls:
  - start: [120.0, -100.0]
    end: [120.0, 100.0]
    holes:
      - {name: A, center: [120.0, 15.0], width: 3.6}
      - {name: B, center: [120.0, -15.0], width: 3.6}
targets: {A: [140.0, 15.0], B: [140.0, -15.0]}
flocking: {d: 5.0, r: 6.0, d_obstacle: 1.5, r_obstacle: 1.8, c_alpha: 5.0, c_beta: 12.0,
           c_gamma: 1.0, c_gamma_damping: 0.5556, epsilon: 0.1, h_alpha: 0.2, h_beta: 0.9,
           a: 5.0, b: 5.0}
game: {decision_distance: 40.0, hole_trigger: 10.0, queue_radius: 10.0, aim_beyond: 2.0}
control: {dt: 0.05, duration_s: 250.0, max_speed: 5.0, max_accel: 8.0}
