# moving map 03_patrols_sparse: bench/make_heldout.py --suite moving, seed 8000000, layout 1; 3 circles, 0 boxes, 3 patrols
start: [0.0, 0.0]
goal: [350.01, -172.18]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [145.69, -125.94, 13.94]
- [12.91, -90.49, 14.58]
- [267.05, -216.47, 15.74]
rectangles: []
moving:
- radius: 10.58
  speed: 4.21
  waypoints:
  - [143.01, -150.24]
  - [206.91, -21.89]
  offset: 206.95
  mode: pingpong
- radius: 9.49
  speed: 9.1
  waypoints:
  - [190.56, -181.66]
  - [257.08, -38.55]
  offset: 118.94
  mode: pingpong
- radius: 13.68
  speed: 3.94
  waypoints:
  - [183.89, -211.5]
  - [206.8, 19.31]
  offset: 342.13
  mode: pingpong
