# moving map 08_patrols_medium: bench/make_heldout.py --suite moving, seed 8000001, layout 2; 4 circles, 2 boxes, 3 patrols
start: [0.0, 0.0]
goal: [325.02, 75.01]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [368.51, 5.3, 24.79]
- [255.79, 36.47, 24.04]
- [134.77, -23.28, 16.9]
- [243.98, -44.69, 29.45]
rectangles:
- [187.06, -17.26, 245.37, 2.34]
- [179.48, -52.96, 216.07, 12.55]
moving:
- radius: 10.29
  speed: 4.42
  waypoints:
  - [258.25, 1.5]
  - [220.39, 108.96]
  offset: 158.59
  mode: pingpong
- radius: 12.64
  speed: 5.69
  waypoints:
  - [168.8, -35.49]
  - [93.23, 95.97]
  offset: 278.99
  mode: pingpong
- radius: 8.34
  speed: 8.22
  waypoints:
  - [139.61, -39.62]
  - [41.23, 81.36]
  offset: 210.82
  mode: pingpong
