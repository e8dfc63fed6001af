# Three holes in one wall, unevenly spaced and off-centre from the swarm: the first-level game
# generalises to a balanced assignment by distance (Hungarian method) for more than two holes.
name: three_holes
swarm: {count: 24, altitude: 10.0, spawn: {center: [0.0, 8.0]}}
walls:
  - start: [60.0, -80.0]
    end: [60.0, 80.0]
    holes:
      - {name: west, center: [60.0, -22.0], width: 3.8}
      - {name: middle, center: [60.0, 4.0], width: 3.6}
      - {name: east, center: [60.0, 27.0], width: 4.0}
targets: {west: [90.0, -25.0], middle: [90.0, 4.0], east: [90.0, 30.0]}
