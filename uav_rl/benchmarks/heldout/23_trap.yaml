# held-out map 23_trap: bench/make_heldout.py, seed 7000003, layout 5; 2 circles, 3 boxes
start: [0.0, 0.0]
goal: [366.71, -37.71]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [382.54, -85.42, 18.07]
- [93.91, 6.11, 34.62]
rectangles:
- [270.56, -44.98, 278.56, -13.32]
- [156.37, -21.32, 278.56, -13.32]
- [156.37, -44.98, 278.56, -36.98]
