# Short scenario for fast end-to-end tests: about 50 m, three obstacles, one S-bend.
name: short
description: >-
  50 m x 30 m lot, three obstacles; the improved APF passes the first two on alternate sides and
  reaches a goal 4 m beside the third. Peak smoothed curvature about 0.1 1/m.
bounds_m: [0.0, 0.0, 60.0, 30.0]
start: {x_m: 5.0, y_m: 12.0, yaw_rad: 0.58}
goal: {x_m: 52.0, y_m: 15.0, yaw_rad: 0.0}
road_adhesion_mu: 0.85
set_speed_kmh: 30.0
initial_speed_mps: 5.0
goal_tolerance_m: 1.5
time_limit_s: 40.0
obstacles:
  - {id: cone_cluster, x_m: 18.0, y_m: 10.0, radius_m: 3.0}
  - {id: parked_van, x_m: 33.0, y_m: 19.0, radius_m: 3.5}
  - {id: bollard, x_m: 46.0, y_m: 8.0, radius_m: 1.0}
