# held-out map 18_trap: bench/make_heldout.py, seed 7000003, layout 0; 0 circles, 3 boxes
start: [0.0, 0.0]
goal: [5.26, 304.03]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles: []
rectangles:
- [-17.65, 186.69, 20.25, 194.69]
- [12.25, 42.79, 20.25, 194.69]
- [-17.65, 42.79, -9.65, 194.69]
