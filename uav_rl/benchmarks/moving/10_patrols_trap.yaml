# moving map 10_patrols_trap: bench/make_heldout.py --suite moving, seed 8000002, layout 0; 4 circles, 4 boxes, 4 patrols
start: [0.0, 0.0]
goal: [328.0, -181.91]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [370.91, 3.54, 25.55]
- [25.59, -121.71, 13.52]
- [170.04, -25.37, 28.74]
- [206.02, 2.6, 18.09]
rectangles:
- [54.02, -240.49, 86.34, -189.53]
- [-40.65, 56.56, -24.54, 105.79]
- [168.68, -136.23, 176.68, -106.73]
- [168.68, -75.03, 176.68, -35.71]
moving:
- radius: 12.53
  speed: 3.84
  waypoints:
  - [31.18, -116.38]
  - [139.96, 21.47]
  offset: 23.63
  mode: pingpong
- radius: 9.12
  speed: 9.74
  waypoints:
  - [58.77, -96.09]
  - [138.97, -13.58]
  offset: 153.83
  mode: pingpong
- radius: 9.19
  speed: 4.86
  waypoints:
  - [152.26, -205.69]
  - [160.45, 32.26]
  offset: 96.72
  mode: pingpong
- radius: 10.91
  speed: 6.6
  waypoints:
  - [206.94, -168.55]
  - [241.43, -80.12]
  offset: 49.74
  mode: pingpong
