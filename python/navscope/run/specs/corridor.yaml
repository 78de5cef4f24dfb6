# A 2 m x 50 m corridor driven along its axis (x): the geometry cannot fix the position along it.
name: corridor
world: corridor
seed: 0
duration: 25
solutions: [ground-truth, encoder, ins, vo-interp-at, vo-plicp-map]
expect:
  - description: in corridor, vo-interp-at flags degenerate geometry along the corridor axis (from meta-data)
    solution: vo-interp-at
    cause: degenerate-geometry
    axis: x
    detector: meta-data
    between: [5, 20]
  - description: in corridor, the weak direction is never named across the corridor
    solution: vo-interp-at
    cause: degenerate-geometry
    axis: y
    present: false
  - description: in corridor, vo-plicp-map (matched against its local map) flags the same degenerate axis
    solution: vo-plicp-map
    cause: degenerate-geometry
    axis: x
    detector: meta-data
    between: [5, 20]
