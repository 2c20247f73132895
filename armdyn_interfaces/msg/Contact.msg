# One robot contact point against one surface.
uint8 SEPARATED=0
uint8 STICKING=1
uint8 SLIDING=2
string frame                        # robot frame whose origin touches
string surface                      # ContactSurface.name
uint8 state                         # SEPARATED, STICKING or SLIDING
geometry_msgs/Point position        # the contact point, base frame (m)
geometry_msgs/Vector3 force         # BY the surface ON the robot, base axes (N)
float64 gap                         # signed distance to the plane (m), > 0 in free space
