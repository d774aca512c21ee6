# held-out map 00_sparse: bench/make_heldout.py, seed 7000000, layout 0; 2 circles, 0 boxes
start: [0.0, 0.0]
goal: [240.06, 153.47]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [50.3, 63.97, 34.55]
- [-46.3, 80.12, 15.76]
rectangles: []
