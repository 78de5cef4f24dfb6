# Where does wheel odometry and VO break as the floor gets slippery and the drive faster?
name: friction-speed
worlds: [box-room]
seeds: [1, 2]
duration: 20
solutions: [encoder, ins, vo-nn-at, vo-plicp-at]
sweep:
  floor.friction: [0.1, 0.4, 1.0]
  drive.speed: [0.3, 0.5, 0.7]   # the P2AT drives at most 0.7 m/s
metrics: [ate_m.rmse, final_error.pos_m, completeness]
