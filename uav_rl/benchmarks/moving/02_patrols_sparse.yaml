# moving map 02_patrols_sparse: bench/make_heldout.py --suite moving, seed 8000000, layout 0; 1 circles, 0 boxes, 3 patrols
start: [0.0, 0.0]
goal: [-163.22, 314.2]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [17.45, 320.18, 32.13]
rectangles: []
moving:
- radius: 11.72
  speed: 7.06
  waypoints:
  - [-41.11, 272.44]
  - [-194.09, 180.31]
  offset: 121.1
  mode: pingpong
- radius: 12.72
  speed: 7.21
  waypoints:
  - [-87.86, 285.15]
  - [-171.66, 214.4]
  offset: 190.05
  mode: pingpong
- radius: 10.68
  speed: 9.25
  waypoints:
  - [-31.9, 240.01]
  - [-209.52, 224.72]
  offset: 249.3
  mode: pingpong
