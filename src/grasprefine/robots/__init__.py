"""Robot arms: the UR5's kinematics and mounting."""
