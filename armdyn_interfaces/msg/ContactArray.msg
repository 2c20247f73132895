# Every robot contact point against every surface at one instant.
std_msgs/Header header              # frame_id = base_frame
armdyn_interfaces/Contact[] contacts
