# the built-in dense_moving map (uav_rl.env.maps)
start: [0.0, 0.0]
goal: [250.0, 250.0]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [40, 30, 14]
- [90, 20, 16]
- [140, 40, 15]
- [200, 30, 14]
- [30, 90, 15]
- [80, 80, 18]
- [135, 100, 16]
- [190, 95, 15]
- [235, 120, 14]
- [45, 150, 16]
- [100, 140, 14]
- [150, 160, 18]
- [205, 160, 14]
- [70, 205, 15]
- [120, 210, 14]
- [175, 220, 16]
- [230, 200, 12]
rectangles:
- [-10, 235, 40, 260]
- [245, 40, 270, 90]
moving:
- radius: 8.0
  speed: 5.0
  waypoints:
  - [-30.0, 60.0]
  - [60.0, -30.0]
  offset: 30.0
  mode: pingpong
- radius: 8.0
  speed: 6.0
  waypoints:
  - [60.0, 170.0]
  - [170.0, 60.0]
  offset: 0.0
  mode: pingpong
- radius: 9.0
  speed: 4.0
  waypoints:
  - [120.0, 250.0]
  - [255.0, 170.0]
  offset: 50.0
  mode: pingpong
- radius: 7.0
  speed: 8.0
  waypoints:
  - [0.0, 120.0]
  - [0.0, 230.0]
  - [110.0, 260.0]
  offset: 20.0
  mode: pingpong
