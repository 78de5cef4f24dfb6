# box-room's walls, obstacles and route on a slippery floor (a wet or polished patch over most of the room):
# the wheels slip when the robot accelerates and turns, so its encoder odometry drifts more.
name: slippery
description: box-room on a low-friction floor patch (friction 0.12) covering most of the room.
walls:
  - [[0, 0], [8, 0], [8, 6], [0, 6], [0, 0]]
obstacles:
  - {box: {center: [4.0, 3.0], size: [0.8, 0.5], yaw: 0.3}}
  - {cylinder: {center: [6.0, 1.5], radius: 0.2}}
floor:
  - {polygon: [[0.1, 0.1], [7.9, 0.1], [7.9, 5.9], [0.1, 5.9]], friction: 0.12}
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[4.5, 1.2], [6.8, 3.0], [5.5, 5.0], [2.0, 4.8], [1.2, 2.0]]
  speed: 0.5
