# A long featureless corridor, 2 m wide and 50 m long (more than twice the laser's 20 m range): from its middle
# the laser sees two parallel walls and nothing that fixes the position along them.
name: corridor
description: A 2 m x 50 m corridor with closed ends; the drive goes down its axis.
walls:
  - [[0, 0], [50, 0]]
  - [[0, 2], [50, 2]]
  - [[0, 0], [0, 2]]
  - [[50, 0], [50, 2]]
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[25.0, 1.0], [48.5, 1.0]]
  speed: 0.6
