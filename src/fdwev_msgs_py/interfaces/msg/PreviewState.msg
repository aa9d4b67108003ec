# Fuzzy preview (paper, section 4): preview time and distance, and the tracking deviations at the
# vehicle and at the preview point. Signs are REP-103: positive to the left.

# Stamp of the odometry sample it was computed from.
std_msgs/Header header
# Preview time T_p from the fuzzy controller [s].
float64 preview_time_s
# Effective preview distance L_eff = T_p * V_ref [m].
float64 preview_distance_m
# Arc length of the vehicle's projection onto the reference path [m].
float64 arc_length_m
# Vehicle offset from the path, positive when the vehicle is left of the path [m].
float64 lateral_deviation_m
# Vehicle yaw minus path yaw [rad].
float64 heading_error_rad
# Path curvature at the vehicle and at the preview point [1/m].
float64 curvature_at_vehicle_1pm
float64 curvature_at_preview_1pm
# Lateral position of the preview point in the vehicle frame (the paper's y_L2) [m].
float64 preview_lateral_offset_m
# Reference speed and acceleration at the vehicle's position [m/s], [m/s^2].
float64 reference_speed_mps
float64 reference_acceleration_mps2
