# moving map 05_patrols_sparse: bench/make_heldout.py --suite moving, seed 8000000, layout 3; 2 circles, 0 boxes, 4 patrols
start: [0.0, 0.0]
goal: [58.81, 261.52]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [34.36, 174.09, 30.03]
- [79.33, -25.22, 14.11]
rectangles: []
moving:
- radius: 13.94
  speed: 3.04
  waypoints:
  - [113.12, 146.66]
  - [-28.79, 228.39]
  offset: 59.46
  mode: pingpong
- radius: 12.1
  speed: 4.1
  waypoints:
  - [58.23, 28.93]
  - [-31.36, 90.55]
  offset: 51.65
  mode: pingpong
- radius: 13.84
  speed: 6.19
  waypoints:
  - [57.86, 74.37]
  - [-28.53, 56.11]
  offset: 60.44
  mode: pingpong
- radius: 9.1
  speed: 6.87
  waypoints:
  - [108.41, 17.15]
  - [-74.87, 132.01]
  offset: 59.73
  mode: pingpong
