# held-out map 03_sparse: bench/make_heldout.py, seed 7000000, layout 3; 2 circles, 1 boxes
start: [0.0, 0.0]
goal: [352.75, -94.5]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [-45.12, -100.6, 24.98]
- [147.89, -153.9, 33.88]
rectangles:
- [401.18, -71.59, 468.25, -54.37]
