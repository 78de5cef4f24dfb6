# box-room on a slippery floor: the wheels slip in the turns and the encoder odometry pays for it.
name: slippery
world: slippery
seed: 0
duration: 30
solutions: [ground-truth, encoder, ins, vo-interp-at, vo-plicp-map]
expect:
  - description: in slippery, the encoder shows wheel slip (with ground truth)
    solution: encoder
    cause: wheel-slip
    detector: ground-truth
  - description: in slippery, the encoder's slip is also seen from meta-data alone (VO and INS disagree with it)
    solution: encoder
    cause: wheel-slip
    detector: meta-data
  - description: in slippery, no solution has an unexplained singularity
    solution: "*"
    cause: unexplained
    present: false
