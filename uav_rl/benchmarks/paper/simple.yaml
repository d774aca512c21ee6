# the paper's simple map (uav_rl.env.maps)
start: [0.0, 0.0]
goal: [250.0, 250.0]
goal_radius: 12.0
bounds:
- [-300.0, 800.0]
- [-300.0, 800.0]
circles:
- [70, 40, 25]
- [125, 125, 40]
- [60, 170, 30]
- [190, 80, 30]
- [215, 190, 22]
rectangles: []
