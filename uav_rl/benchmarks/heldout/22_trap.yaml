# held-out map 22_trap: bench/make_heldout.py, seed 7000003, layout 4; 0 circles, 2 boxes
start: [0.0, 0.0]
goal: [288.82, 271.89]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles: []
rectangles:
- [168.55, 100.04, 176.55, 169.74]
- [168.55, 203.07, 176.55, 256.36]
