# the built-in mixed_moving map (uav_rl.env.maps)
start: [0.0, 0.0]
goal: [250.0, 250.0]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [60, 110, 28]
- [170, 55, 25]
- [205, 175, 24]
rectangles:
- [20, 20, 70, 60]
- [95, 70, 150, 185]
- [150, 205, 230, 230]
- [-40, 150, 15, 200]
moving:
- radius: 10.0
  speed: 5.0
  waypoints:
  - [-20.0, 120.0]
  - [110.0, -10.0]
  offset: 40.0
  mode: pingpong
- radius: 9.0
  speed: 6.0
  waypoints:
  - [150.0, 90.0]
  - [260.0, 120.0]
  offset: 0.0
  mode: pingpong
- radius: 10.0
  speed: 4.0
  waypoints:
  - [60.0, 150.0]
  - [75.0, 280.0]
  offset: 60.0
  mode: pingpong
- radius: 8.0
  speed: 7.0
  waypoints:
  - [170.0, 245.0]
  - [200.0, 300.0]
  - [290.0, 300.0]
  - [300.0, 190.0]
  offset: 0.0
  mode: loop
