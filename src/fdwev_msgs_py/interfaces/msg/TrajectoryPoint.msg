# One point of the reference trajectory.
# Arc length from the trajectory's start [m].
float64 arc_length_m
# Position in the map frame [m].
float64 x_m
float64 y_m
# Path heading, counter-clockwise from map x [rad].
float64 yaw_rad
# Signed path curvature, positive when turning left [1/m].
float64 curvature_1pm
# Planned speed and longitudinal acceleration [m/s], [m/s^2].
float64 speed_mps
float64 acceleration_mps2
