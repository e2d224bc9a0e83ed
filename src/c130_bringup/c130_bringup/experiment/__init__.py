"""What a campaign plans, without ROS: its config, its conditions and their identity."""
