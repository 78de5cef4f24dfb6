# The box room driven by a robot with two quirks of real robots: logged odometry that stalls (freezes for
# 0.4 s, about 4 scans, then releases the accumulated motion in one jump) and lags 20 ms, and an interlaced
# laser (each scan two interleaved sweeps, the odd beams 12 ms after the even ones, as a SICK LMS at 0.5 deg).
name: real-quirks
description: An 8 x 6 m room with a box and a cylinder, odometry that stalls and lags, and an interlaced laser.
walls:
  - [[0, 0], [8, 0], [8, 6], [0, 6], [0, 0]]
obstacles:
  - {box: {center: [4.0, 3.0], size: [0.8, 0.5], yaw: 0.3}}
  - {cylinder: {center: [6.0, 1.5], radius: 0.2}}
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[4.5, 1.2], [6.8, 3.0], [5.5, 5.0], [2.0, 4.8], [1.2, 2.0]]
  speed: 0.5
quirks:
  odometry:
    latency: 0.02
    stall_every: 5.0
    stall_samples: 20
  laser:
    interlace: 0.012
