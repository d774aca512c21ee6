# held-out map 12_dense: bench/make_heldout.py, seed 7000002, layout 0; 3 circles, 2 boxes
start: [0.0, 0.0]
goal: [273.87, 22.96]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [-11.18, 59.48, 15.87]
- [90.7, 68.11, 22.17]
- [246.94, -43.83, 33.92]
rectangles:
- [-38.49, 41.83, -0.49, 70.51]
- [195.42, 29.97, 212.53, 49.33]
