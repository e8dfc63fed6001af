# Two walls in a row, the first at 30 degrees to the swarm's heading, the second with a
# single hole: the swarm splits, passes, then queues again at the next wall.
name: oblique_two_walls
swarm: {count: 12, altitude: 12.0}
walls:
  - start: [30.0, -60.0]
    end: [90.0, 43.92]
    holes:
      - {name: A1, center: [57.0, -13.235], width: 3.6}
      - {name: B1, center: [42.0, -39.216], width: 3.6}
  - start: [120.0, -80.0]
    end: [120.0, 40.0]
    holes:
      - {name: C2, center: [120.0, -20.0], width: 4.0}
targets: {A1: [74.3, -23.2], B1: [59.3, -49.2], C2: [150.0, -20.0]}
