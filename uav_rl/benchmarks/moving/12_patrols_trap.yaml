# moving map 12_patrols_trap: bench/make_heldout.py --suite moving, seed 8000002, layout 2; 3 circles, 5 boxes, 3 patrols
start: [0.0, 0.0]
goal: [-24.11, 371.2]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [10.68, 140.21, 24.59]
- [23.69, 410.25, 26.68]
- [-56.43, 56.18, 13.04]
rectangles:
- [-53.13, 219.6, 8.49, 227.6]
- [0.49, 155.86, 8.49, 227.6]
- [-53.13, 155.86, -45.13, 227.6]
- [-101.11, 240.72, -27.39, 248.72]
- [15.17, 240.72, 75.59, 248.72]
moving:
- radius: 12.4
  speed: 9.69
  waypoints:
  - [98.97, 80.38]
  - [-115.4, 172.57]
  offset: 18.53
  mode: pingpong
- radius: 11.29
  speed: 7.79
  waypoints:
  - [84.0, 207.74]
  - [-111.62, 217.32]
  offset: 306.34
  mode: pingpong
- radius: 10.46
  speed: 5.9
  waypoints:
  - [79.45, 244.66]
  - [-104.3, 137.82]
  offset: 282.8
  mode: pingpong
