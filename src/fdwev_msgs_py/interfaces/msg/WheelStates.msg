# Measured state of the four wheels, indexed FL, FR, RL, RR.
uint8 FL=0
uint8 FR=1
uint8 RL=2
uint8 RR=3

std_msgs/Header header
# Actual road-wheel steering angle, positive to the left [rad].
float64[4] steering_angle_rad
# Wheel spin speed [rad/s].
float64[4] angular_speed_radps
# Torque applied by the motor after its lag and limits [N m].
float64[4] torque_nm
# Longitudinal slip ratio (omega r - v_x,wheel) / max(|v_x,wheel|, eps) [-].
float64[4] longitudinal_slip
# Tyre slip angle, positive when the tyre produces a force to the left [rad].
float64[4] slip_angle_rad
# Normal load on the tyre [N].
float64[4] normal_load_n
# Tyre forces in the wheel frame: longitudinal and lateral [N].
float64[4] longitudinal_force_n
float64[4] lateral_force_n
