# The box room with two quirks of real robots: logged odometry that stalls every 5 s (frozen for 0.4 s, then
# the accumulated motion released in one jump) and an interlaced laser (odd beams 12 ms after the even ones).
# The stall is found and named as what it is, not as wheel slip; the robust VO (its first guess checked
# against the constant-velocity prediction) is not thrown by the encoder's jumps.
name: real-quirks
world: real-quirks
seed: 0
duration: 30
solutions: [ground-truth, encoder, ins, vo-interp-at, vo-plicp-at, vo-plicp-map]
guess_policy: robust
expect:
  - description: in real-quirks, the encoder's stalls are named odometry-stall from meta-data alone
    solution: encoder
    cause: odometry-stall
    detector: meta-data
  - description: in real-quirks, no stall is mistaken for wheel slip
    solution: encoder
    cause: wheel-slip
    present: false
  - description: in real-quirks, vo-plicp-at stays accurate through the stalls (ATE rmse <= 0.15 m)
    solution: vo-plicp-at
    metric: ate_m.rmse
    max: 0.15
  - description: in real-quirks, vo-interp-at stays accurate through the stalls (ATE rmse <= 0.15 m)
    solution: vo-interp-at
    metric: ate_m.rmse
    max: 0.15
