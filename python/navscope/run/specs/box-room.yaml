# A feature-rich room: nothing about the geometry or the sensors should trouble the good matchers.
name: box-room
world: box-room
seed: 0
duration: 25
solutions: [ground-truth, encoder, ins, vo-interp-at, vo-plicp-at, vo-plicp-map]
expect:
  - description: in box-room no solution has an unexplained singularity
    solution: "*"
    cause: unexplained
    present: false
  - description: in box-room the geometry is never degenerate
    solution: "vo-*"
    cause: degenerate-geometry
    present: false
  - description: in box-room the scan matchers see no sensor dropout
    solution: "vo-*"
    cause: sensor-dropout
    present: false
