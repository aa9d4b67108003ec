# Command to the four wheels of the full drive-by-wire chassis.
# Arrays are indexed FL, FR, RL, RR (constants below).
uint8 FL=0
uint8 FR=1
uint8 RL=2
uint8 RR=3

# Stamp of the SteeringCommand (and so of the odometry sample) this command answers.
std_msgs/Header header
# Road-wheel steering angle about z, positive to the left (REP-103) [rad].
float64[4] steering_angle_rad
# Drive (positive) or brake (negative) torque at the wheel [N m].
float64[4] torque_nm
