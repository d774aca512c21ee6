# moving map 13_patrols_trap: bench/make_heldout.py --suite moving, seed 8000002, layout 3; 1 circles, 4 boxes, 5 patrols
start: [0.0, 0.0]
goal: [302.81, -55.89]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [351.39, -6.02, 31.14]
rectangles:
- [302.24, -2.65, 362.13, 28.87]
- [226.46, -42.36, 234.46, -12.36]
- [104.32, -20.36, 234.46, -12.36]
- [104.32, -42.36, 234.46, -34.36]
moving:
- radius: 13.58
  speed: 8.85
  waypoints:
  - [85.23, -120.62]
  - [83.01, 89.56]
  offset: 333.47
  mode: pingpong
- radius: 9.7
  speed: 7.16
  waypoints:
  - [87.4, -77.93]
  - [140.37, 35.89]
  offset: 165.08
  mode: pingpong
- radius: 12.12
  speed: 7.53
  waypoints:
  - [181.74, -97.66]
  - [243.6, 19.15]
  offset: 198.27
  mode: pingpong
- radius: 8.61
  speed: 3.51
  waypoints:
  - [111.15, -62.15]
  - [106.35, 22.01]
  offset: 82.58
  mode: pingpong
- radius: 13.09
  speed: 6.98
  waypoints:
  - [117.26, -128.68]
  - [181.25, 73.58]
  offset: 214.42
  mode: pingpong
