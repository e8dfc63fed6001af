# The paper's scenario (Lin et al. 2023, Figs. 3-10): N = 28 UAVs, one wall, two 3.6 m holes.
# Geometry of the reference interpretation (docs/algorithm.md); every parameter not given here takes its paper default.
name: two_holes_n28
origin: {lat: 47.397742, lon: 8.545594, alt: 488.0}
vehicle: {width: 2.0}
swarm:
  count: 28
  altitude: 10.0
  spawn: {center: [0.0, 0.0], radius: null, min_spacing: 2.5, seed: 0}
vehicles: []
walls:
  - start: [50.0, -100.0]
    end: [50.0, 100.0]
    holes:
      - {name: A, center: [50.0, 15.0], width: 3.6}
      - {name: B, center: [50.0, -15.0], width: 3.6}
targets: {A: [70.0, 15.0], B: [70.0, -15.0]}
flocking: {d: 5.0, r: 6.0, d_obstacle: 1.5, r_obstacle: 1.8, c_alpha: 5.0, c_beta: 12.0,
           c_gamma: 1.0, c_gamma_damping: 0.5556, epsilon: 0.1, h_alpha: 0.2, h_beta: 0.9,
           a: 5.0, b: 5.0}
game: {decision_distance: 40.0, hole_trigger: 10.0, queue_radius: 10.0, aim_beyond: 2.0}
control: {dt: 0.05, duration_s: 160.0, max_speed: 5.0, max_accel: 8.0}
