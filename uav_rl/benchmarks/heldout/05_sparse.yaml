# held-out map 05_sparse: bench/make_heldout.py, seed 7000000, layout 5; 1 circles, 1 boxes
start: [0.0, 0.0]
goal: [-231.84, 286.72]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [-19.79, 222.27, 25.9]
rectangles:
- [-85.13, 91.7, -69.46, 114.22]
