# Collision detection from the momentum observer's external torques.
std_msgs/Header header
bool detected
string[] joint_names                # model order
float64[] external_torques          # tau_ext at the last input (N*m or N)
float64[] thresholds                # per joint (N*m or N); 0 = no detection on that joint
string[] over_threshold             # joints whose |tau_ext| exceeds their threshold
