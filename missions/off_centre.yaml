# Both holes well to one side of the swarm, of different widths, the wall farther out: the
# first-level game must not assume the holes straddle the swarm. Used by the sim tests and
# benchmarks/passage.py; every parameter not given here takes its default.
name: off_centre
swarm: {count: 16}
walls:
  - start: [70, -150]
    end: [70, 150]
    holes:
      - {name: L, center: [70, 38], width: 3.8}
      - {name: R, center: [70, 64], width: 4.4}
targets: {L: [100, 38], R: [100, 64]}
