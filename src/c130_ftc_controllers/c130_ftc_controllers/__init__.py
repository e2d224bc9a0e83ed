"""Fault-tolerant controllers for the C-130 fuel system: ROS-free cores (MPC, variable
n-step tree backup, offline and online RL, baselines) and one thin node around them."""
