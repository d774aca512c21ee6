# held-out map 11_medium: bench/make_heldout.py, seed 7000001, layout 5; 3 circles, 2 boxes
start: [0.0, 0.0]
goal: [340.15, 2.16]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [248.69, 7.15, 28.01]
- [-54.24, -11.09, 24.65]
- [85.6, 23.43, 14.47]
rectangles:
- [166.72, 10.31, 208.05, 25.37]
- [-19.07, 40.68, 8.15, 109.15]
