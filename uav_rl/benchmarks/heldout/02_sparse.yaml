# held-out map 02_sparse: bench/make_heldout.py, seed 7000000, layout 2; 2 circles, 0 boxes
start: [0.0, 0.0]
goal: [-228.45, 386.11]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [2.5, 413.18, 20.32]
- [4.08, 418.71, 15.81]
rectangles: []
