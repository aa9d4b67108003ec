# The scenario's obstacles; header.frame_id is the map frame.
std_msgs/Header header
Obstacle[] obstacles
