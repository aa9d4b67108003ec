# The park of the paper's end-to-end runs (section 5): a 100 m x 60 m lot with eight static
# obstacles of 2-5 m radius. The improved APF threads between them on a 100 m path whose smoothed
# curvature alternates between about +-0.1 1/m (peak 0.118 1/m: "considerable curvature"), so the
# 50 km/h run must brake to about 21 km/h before each bend. With the circle-model inflation the
# body keeps at least 3.2 m from every obstacle along the planned path.
name: park
description: >-
  100 m x 60 m park, eight obstacles; start bottom left heading along the first leg of the path,
  goal top right. Runs override set_speed_kmh to 30 and 50.
bounds_m: [0.0, 0.0, 100.0, 60.0]
start: {x_m: 6.0, y_m: 10.0, yaw_rad: 0.43}
goal: {x_m: 94.0, y_m: 50.0, yaw_rad: 0.0}
road_adhesion_mu: 0.85
set_speed_kmh: 30.0
# The car enters the park at 30 km/h (the paper's runs start at speed); at 50 km/h it accelerates.
initial_speed_mps: 8.33
goal_tolerance_m: 1.5
time_limit_s: 90.0
obstacles:
  - {id: kiosk, x_m: 25.0, y_m: 12.0, radius_m: 3.0}
  - {id: bollard_group, x_m: 40.0, y_m: 22.0, radius_m: 2.0}
  - {id: fountain, x_m: 55.0, y_m: 30.0, radius_m: 4.0}
  - {id: parked_car, x_m: 70.0, y_m: 40.0, radius_m: 2.5}
  - {id: pavilion, x_m: 30.0, y_m: 40.0, radius_m: 5.0}
  - {id: tree_cluster, x_m: 80.0, y_m: 15.0, radius_m: 4.0}
  - {id: container, x_m: 86.0, y_m: 38.0, radius_m: 3.5}
  - {id: bench_group, x_m: 60.0, y_m: 10.0, radius_m: 3.0}
