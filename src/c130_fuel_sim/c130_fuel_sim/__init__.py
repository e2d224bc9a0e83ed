"""The C-130 fuel-transfer plant: a ROS-free model core and the nodes around it."""
