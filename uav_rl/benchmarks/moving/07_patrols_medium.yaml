# moving map 07_patrols_medium: bench/make_heldout.py --suite moving, seed 8000001, layout 1; 5 circles, 1 boxes, 3 patrols
start: [0.0, 0.0]
goal: [-262.64, -1.54]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [-92.3, 35.46, 12.18]
- [-98.48, 28.08, 30.71]
- [-253.61, 46.4, 15.72]
- [-38.65, 47.89, 23.66]
- [-61.97, -8.08, 29.56]
rectangles:
- [18.18, 42.36, 42.54, 67.4]
moving:
- radius: 12.97
  speed: 3.03
  waypoints:
  - [-155.13, 81.71]
  - [-81.37, -83.09]
  offset: 15.37
  mode: pingpong
- radius: 13.94
  speed: 8.67
  waypoints:
  - [-86.8, 69.16]
  - [-74.56, -70.1]
  offset: 36.49
  mode: pingpong
- radius: 9.01
  speed: 7.62
  waypoints:
  - [-221.97, 41.96]
  - [-182.75, -44.33]
  offset: 168.41
  mode: pingpong
