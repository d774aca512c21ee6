# moving map 04_patrols_sparse: bench/make_heldout.py --suite moving, seed 8000000, layout 2; 2 circles, 1 boxes, 5 patrols
start: [0.0, 0.0]
goal: [66.91, 399.66]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [77.34, 220.58, 16.35]
- [-40.71, 167.9, 34.52]
rectangles:
- [-54.32, 92.72, 13.42, 152.31]
moving:
- radius: 12.7
  speed: 9.9
  waypoints:
  - [61.54, 118.61]
  - [-19.89, 130.12]
  offset: 128.31
  mode: pingpong
- radius: 12.12
  speed: 8.35
  waypoints:
  - [130.65, 187.92]
  - [-71.87, 163.18]
  offset: 400.11
  mode: pingpong
- radius: 13.15
  speed: 7.19
  waypoints:
  - [85.12, 258.71]
  - [2.98, 267.56]
  offset: 7.68
  mode: pingpong
- radius: 10.47
  speed: 9.27
  waypoints:
  - [117.0, 117.09]
  - [-85.21, 72.77]
  offset: 127.12
  mode: pingpong
- radius: 13.23
  speed: 3.63
  waypoints:
  - [98.77, 225.8]
  - [-17.2, 261.44]
  offset: 213.61
  mode: pingpong
