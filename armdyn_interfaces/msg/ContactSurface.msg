# A plane the robot can touch: the half-space on the side of `normal` is free.
string name
geometry_msgs/Point point           # a point of the plane, base frame (m)
geometry_msgs/Vector3 normal        # into free space (normalised by the receiver; zero is rejected)
float64 friction                    # Coulomb coefficient mu >= 0
