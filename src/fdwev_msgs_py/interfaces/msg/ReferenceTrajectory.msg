# The planner's smoothed path with its speed profile, sampled at a fixed arc-length step.
# header.frame_id is the map frame.
std_msgs/Header header
TrajectoryPoint[] points
