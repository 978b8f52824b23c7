"""Retargeting core (ROS-free): robot hand kinematics, DexPilot's objective, the solver."""
