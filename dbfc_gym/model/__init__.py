"""The controller's model of the robot: Pinocchio dynamics of the same MJCF the plant simulates."""
