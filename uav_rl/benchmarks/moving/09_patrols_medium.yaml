# moving map 09_patrols_medium: bench/make_heldout.py --suite moving, seed 8000001, layout 3; 4 circles, 2 boxes, 5 patrols
start: [0.0, 0.0]
goal: [232.32, 115.89]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [160.81, 18.51, 29.84]
- [92.79, 30.07, 12.15]
- [45.52, 79.16, 26.32]
- [290.66, 83.69, 19.41]
rectangles:
- [240.19, -17.03, 297.73, 25.58]
- [-18.24, 68.2, 20.75, 137.73]
moving:
- radius: 12.9
  speed: 5.13
  waypoints:
  - [209.71, 3.83]
  - [105.63, 153.48]
  offset: 164.18
  mode: pingpong
- radius: 10.22
  speed: 9.46
  waypoints:
  - [115.21, 3.28]
  - [30.11, 69.22]
  offset: 120.64
  mode: pingpong
- radius: 13.13
  speed: 3.53
  waypoints:
  - [117.64, 0.35]
  - [21.26, 68.95]
  offset: 26.41
  mode: pingpong
- radius: 13.95
  speed: 4.65
  waypoints:
  - [130.21, 9.15]
  - [110.75, 111.06]
  offset: 90.46
  mode: pingpong
- radius: 13.12
  speed: 6.05
  waypoints:
  - [193.41, -4.53]
  - [156.41, 179.04]
  offset: 361.16
  mode: pingpong
