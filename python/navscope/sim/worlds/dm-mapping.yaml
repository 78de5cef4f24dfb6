# An elemental mapping test world in the spirit of the RoboCup 2007 Virtual Robots mapping world (DM-Mapping):
# sections of varying complexity joined by doorways, driven by a teleoperation-like route of about 250 s.
#
#   y=13 +--------------------------------------------------------------------------------+
#        |  corridor, 2 m wide, 44 m long: door frames to x = 17, then featureless to x = 24  |
#   y=11 +- -+------------------------------------------------------------------------ -+-+
#        | hall (open, 4 pillars) |  cluttered room        | bump room (bump field)         |
#        |                        |                        |                                |
#    y=0 +------------------------+------------------------+--------------------------------+
#       x=0                      x=16                     x=28                            x=44
#
# The route, one singularity per section so that each stands on its own:
#   0-60 s    a loop in the hall while a person walks across it (dynamic obstacle);
#   63.5 s    a 1 s laser dropout in the hall, nobody in view, driving straight;
#   82-126 s  up through the doorway and east along the corridor: degenerate along its axis from x = 16 to
#             x = 24 (until its east end comes within the laser's 20 m);
#   175-187 s down into the bump room and west over the bump field: cable covers and door sills of
#             1.5-2.5 cm that tilt the body (and the scan plane, 0.38 m above the floor) by 3-5 degrees;
#   ~200 s    a waypoint behind the south wall: the robot runs into the wall (about 3/4 into the run) and
#             pushes for a few seconds while its wheels slip, backs off over a polished strip;
#   225-260 s back through the doorway at x = 28 into the cluttered room, where a second person walks
#             (out of sight of the bump room).
name: dm-mapping
description: Hall, cluttered room, bump room and a long corridor joined by doorways; a wall hit at about 3/4 of the run.
walls:
  - [[0, 0], [44, 0], [44, 13], [0, 13], [0, 0]]
  - [[0, 11], [1.0, 11]]
  - [[2.2, 11], [41.5, 11]]
  - [[42.7, 11], [44, 11]]
  - [[16, 0], [16, 2.0]]
  - [[16, 3.2], [16, 11]]
  - [[28, 0], [28, 8.0]]
  - [[28, 9.2], [28, 11]]
obstacles:
  # hall pillars
  - {cylinder: {center: [5.0, 4.0], radius: 0.25}}
  - {cylinder: {center: [5.0, 8.0], radius: 0.25}}
  - {cylinder: {center: [11.0, 4.0], radius: 0.25}}
  - {cylinder: {center: [11.0, 8.0], radius: 0.25}}
  # cluttered room: boxes and bins of many sizes
  - {box: {center: [19.0, 5.0], size: [0.6, 0.4], yaw: 0.2}}
  - {box: {center: [22.0, 3.0], size: [0.5, 0.5], yaw: 0.5}}
  - {box: {center: [25.0, 5.5], size: [1.0, 0.3], yaw: -0.3}}
  - {box: {center: [21.0, 9.3], size: [0.8, 0.4], yaw: 0.0}}
  - {box: {center: [26.8, 2.0], size: [0.4, 1.2], yaw: 0.1}}
  - {box: {center: [17.2, 9.8], size: [0.5, 0.5], yaw: 0.7}}
  - {cylinder: {center: [18.5, 8.0], radius: 0.2}}
  - {cylinder: {center: [24.0, 2.0], radius: 0.25}}
  - {cylinder: {center: [26.5, 10.0], radius: 0.15}}
  - {cylinder: {center: [20.5, 1.0], radius: 0.15}}
  - {cylinder: {center: [23.5, 9.8], radius: 0.2}}
  # corridor: door frames (pilasters) along its north wall over the first 17 m; past them the corridor is
  # featureless until its east end comes within the laser's 20 m (x = 24)
  - {box: {center: [5.0, 12.88], size: [0.3, 0.16], yaw: 0.0}}
  - {box: {center: [9.0, 12.88], size: [0.3, 0.16], yaw: 0.0}}
  - {box: {center: [13.0, 12.88], size: [0.3, 0.16], yaw: 0.0}}
  - {box: {center: [17.0, 12.88], size: [0.3, 0.16], yaw: 0.0}}
  # bump room: a few crates along the walls
  - {box: {center: [30.0, 1.0], size: [1.2, 0.8], yaw: 0.0}}
  - {box: {center: [43.0, 2.0], size: [1.0, 1.5], yaw: 0.0}}
  # bump room: two rows of shelving units (1.2 m, gaps of 0.3 m) making the aisle of the bump field
  - {box: {center: [34.6, 4.0], size: [1.2, 0.4], yaw: 0.0}}
  - {box: {center: [36.1, 4.0], size: [1.2, 0.4], yaw: 0.0}}
  - {box: {center: [37.6, 4.0], size: [1.2, 0.4], yaw: 0.0}}
  - {box: {center: [39.1, 4.0], size: [1.2, 0.4], yaw: 0.0}}
  - {box: {center: [34.6, 8.0], size: [1.2, 0.4], yaw: 0.0}}
  - {box: {center: [36.1, 8.0], size: [1.2, 0.4], yaw: 0.0}}
  - {box: {center: [37.6, 8.0], size: [1.2, 0.4], yaw: 0.0}}
  - {box: {center: [39.1, 8.0], size: [1.2, 0.4], yaw: 0.0}}
floor:
  # the bump field: cable covers and door sills the wheels must climb
  - {bump: {center: [38.5, 6.0], radius: 0.30, height: 0.02}}
  - {bump: {center: [37.0, 5.8], radius: 0.25, height: 0.015}}
  - {bump: {center: [35.5, 6.2], radius: 0.35, height: 0.025}}
  - {bump: {center: [34.2, 6.0], radius: 0.30, height: 0.02}}
  # a polished strip in the bump room
  - {polygon: [[30.5, 5.0], [32.5, 5.0], [32.5, 7.0], [30.5, 7.0]], friction: 0.2}
movers:
  - {cylinder: {radius: 0.2, height: 1.7}, path: [[10.2, 4.6], [10.2, 7.4]], speed: 0.4}
  # out of sight of the bump room (its doorway looks onto the room's north side): seen only on the way back
  - {cylinder: {radius: 0.2, height: 1.7}, path: [[20.8, 5.9], [24.2, 5.9]], speed: 0.4, delay: 150.0}
route:
  start: [2.0, 2.0, 0.0]
  waypoints:
    - [8.0, 2.0]
    - [13.5, 2.5]
    - [13.5, 9.6]
    - [8.0, 9.8]
    - [8.0, 6.0]
    - [3.0, 6.0]
    - [1.6, 9.6]
    - [1.6, 12.0]
    - [42.1, 12.0]
    - [42.1, 9.5]
    - [40.0, 6.0]
    - [33.0, 6.0]
    - [33.0, -1.0]   # behind the south wall: the wall hit
    - [30.0, 8.6]
    - [26.5, 8.6]
    - [23.0, 7.5]
    - [20.0, 7.0]
    - [17.5, 5.5]
    - [18.0, 2.5]
  speed: 0.55
faults:
  # in the hall, after the person has left the laser's view and before the corridor
  - {sensor: laser, at: 63.5, duration: 1.0, kind: dropout}
