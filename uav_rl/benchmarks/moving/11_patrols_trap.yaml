# moving map 11_patrols_trap: bench/make_heldout.py --suite moving, seed 8000002, layout 1; 3 circles, 2 boxes, 5 patrols
start: [0.0, 0.0]
goal: [-245.45, -94.03]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [-294.83, -87.1, 18.36]
- [-57.22, -149.84, 29.22]
- [45.16, -125.51, 18.97]
rectangles:
- [-119.17, -66.13, -51.59, 0.49]
- [-224.58, -56.16, -104.3, -48.16]
moving:
- radius: 10.64
  speed: 3.17
  waypoints:
  - [-189.35, 38.49]
  - [-99.98, -149.33]
  offset: 242.33
  mode: pingpong
- radius: 10.82
  speed: 3.88
  waypoints:
  - [-127.75, 8.06]
  - [-131.16, -107.24]
  offset: 42.29
  mode: pingpong
- radius: 8.43
  speed: 3.17
  waypoints:
  - [-51.66, 92.58]
  - [-64.8, -137.2]
  offset: 291.67
  mode: pingpong
- radius: 12.04
  speed: 7.73
  waypoints:
  - [-164.51, -15.77]
  - [-132.8, -98.12]
  offset: 2.42
  mode: pingpong
- radius: 8.46
  speed: 3.41
  waypoints:
  - [-139.2, 8.64]
  - [-108.74, -103.62]
  offset: 217.25
  mode: pingpong
