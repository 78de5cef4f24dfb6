# A closed 8 m x 6 m room with two boxes: a short, feature-rich drive for tests.
name: box-room
description: An 8 x 6 m room with two box obstacles; the route visits four corners.
walls:
  - [[0, 0], [8, 0], [8, 6], [0, 6], [0, 0]]
obstacles:
  - {box: {center: [4.0, 3.0], size: [0.8, 0.5], yaw: 0.3}}
  - {cylinder: {center: [6.0, 1.5], radius: 0.2}}
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[4.5, 1.2], [6.8, 3.0], [5.5, 5.0], [2.0, 4.8], [1.2, 2.0]]
  speed: 0.5
