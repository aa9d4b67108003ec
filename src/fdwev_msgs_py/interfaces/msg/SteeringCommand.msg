# Output of a path-tracking controller: the chassis allocation turns it into four wheel angles
# and four wheel torques.

# Stamp of the odometry sample the command was computed from.
std_msgs/Header header
# Equivalent single-track front wheel angle, positive to the left [rad].
float64 front_wheel_angle_rad
# Steering wheel angle = steering_ratio * front wheel angle [rad].
float64 steering_wheel_angle_rad
# Curvature the controller asks for, positive to the left [1/m].
float64 curvature_1pm
# Reference speed and acceleration at the vehicle's position on the path [m/s], [m/s^2].
float64 target_speed_mps
float64 target_acceleration_mps2
# Which controller produced the command ("cc", "mpc" or a plugin's name).
string controller
# Rear axle's single-track wheel angle, positive to the left [rad]. Used by the chassis only with
# steering_mode set: then the tracker commands both axles and front_wheel_angle_rad is the front
# axle's own angle (the ICR lies on the line through both). 0 in front mode.
float64 rear_wheel_angle_rad
# The chassis steering mode the command was computed for ("front" or "four_wheel"; the chassis
# refuses a command of another mode). Empty: not said (bags recorded before this field, or a
# controller that knows no modes): front_wheel_angle_rad is the equivalent single-track angle and
# the chassis steers the rear by its own mode.
string steering_mode
# Empty: a command. Otherwise the tracker refuses to command this step although its inputs are
# valid (the vehicle too far off the trajectory, a stale or missing trajectory, a non-finite
# controller output) and says why; the angles, curvature and targets are then NaN. The chassis
# answers such a step at once with its minimum-risk stop (a lockstep sim would otherwise wait for
# a command that never comes). Empty in bags recorded before this field.
string refusal
