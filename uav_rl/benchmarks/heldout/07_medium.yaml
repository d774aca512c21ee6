# held-out map 07_medium: bench/make_heldout.py, seed 7000001, layout 1; 2 circles, 3 boxes
start: [0.0, 0.0]
goal: [336.11, -78.89]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [103.13, -94.7, 22.1]
- [233.46, -55.52, 16.53]
rectangles:
- [353.97, 42.84, 400.4, 73.6]
- [95.28, 19.22, 132.45, 75.66]
- [149.86, -132.94, 180.1, -83.13]
