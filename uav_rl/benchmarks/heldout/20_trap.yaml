# held-out map 20_trap: bench/make_heldout.py, seed 7000003, layout 2; 2 circles, 3 boxes
start: [0.0, 0.0]
goal: [-14.97, 373.5]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [-62.64, -14.41, 21.79]
- [50.32, 322.3, 28.66]
rectangles:
- [-37.86, 206.0, 32.86, 214.0]
- [24.86, 130.02, 32.86, 214.0]
- [-37.86, 130.02, -29.86, 214.0]
