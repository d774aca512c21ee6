# held-out map 04_sparse: bench/make_heldout.py, seed 7000000, layout 4; 0 circles, 0 boxes
start: [0.0, 0.0]
goal: [273.35, 137.85]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles: []
rectangles: []
