# The mapping world of the study, seed 1: a laser dropout in the hall, a long corridor, a bump field and the
# wall hit at about three quarters of the run, each on its own. The whole route (about 250 s simulated) takes a few seconds.
name: dm-mapping
world: dm-mapping
seed: 1
solutions: [ground-truth, encoder, ins, vo-interp-at, vo-plicp-map]
expect:
  - description: in dm-mapping seed 1 the encoder shows the wall contact (with ground truth)
    solution: encoder
    cause: wall-contact
    detector: ground-truth
    between: [180, 215]
  - description: in dm-mapping seed 1 the wall contact is found from meta-data alone
    solution: encoder
    cause: wall-contact
    detector: meta-data
    between: [180, 215]
  - description: the laser dropout at 63.5 s is found and named
    solution: vo-interp-at
    cause: sensor-dropout
    between: [63, 65.5]
  - description: the long corridor is degenerate along its axis
    solution: vo-interp-at
    cause: degenerate-geometry
    axis: x
    between: [88, 126]
  - description: the bump field tilts the scan plane
    solution: vo-interp-at
    cause: scan-plane-tilt
    between: [175, 188]
  - description: the laser dropout is found on the local-map matcher too
    solution: vo-plicp-map
    cause: sensor-dropout
    between: [63, 65.5]
  - description: the long corridor is degenerate along its axis for the local-map matcher too
    solution: vo-plicp-map
    cause: degenerate-geometry
    axis: x
    between: [88, 126]
