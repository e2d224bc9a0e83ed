"""The ROS graph of a condition: processes started through ``ros2 run``, domains,
the trial client, and the graph that heals."""
