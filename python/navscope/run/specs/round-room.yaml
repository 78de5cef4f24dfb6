# A round room: every pose on a circle about its centre sees the same scan, rotation is unobservable.
name: round-room
world: round-room
seed: 0
duration: 20
solutions: [ground-truth, encoder, ins, vo-interp-at, vo-plicp-map]
expect:
  - description: in round-room, vo-interp-at flags degenerate geometry in rotation
    solution: vo-interp-at
    cause: degenerate-geometry
    axis: rotation
    detector: meta-data
