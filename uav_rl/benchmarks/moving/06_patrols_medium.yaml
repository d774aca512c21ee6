# moving map 06_patrols_medium: bench/make_heldout.py --suite moving, seed 8000001, layout 0; 4 circles, 2 boxes, 3 patrols
start: [0.0, 0.0]
goal: [-261.77, -210.29]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [52.55, -149.79, 12.16]
- [-197.06, -85.58, 16.71]
- [-93.68, 48.05, 31.32]
- [-97.47, -105.32, 31.83]
rectangles:
- [-292.31, -30.61, -240.76, 20.67]
- [-24.54, -116.66, 40.05, -69.98]
moving:
- radius: 12.79
  speed: 7.9
  waypoints:
  - [-185.34, -33.66]
  - [-33.8, -142.39]
  offset: 69.05
  mode: pingpong
- radius: 12.08
  speed: 5.65
  waypoints:
  - [-106.42, 0.12]
  - [-65.17, -137.97]
  offset: 253.18
  mode: pingpong
- radius: 13.16
  speed: 4.06
  waypoints:
  - [-147.23, -47.83]
  - [-78.26, -133.32]
  offset: 206.38
  mode: pingpong
