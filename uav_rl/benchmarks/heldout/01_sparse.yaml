# held-out map 01_sparse: bench/make_heldout.py, seed 7000000, layout 1; 4 circles, 0 boxes
start: [0.0, 0.0]
goal: [-166.59, 250.45]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [-30.09, 211.0, 22.71]
- [-139.41, 291.31, 18.55]
- [-28.39, 149.14, 19.79]
- [-50.6, 105.04, 27.58]
rectangles: []
