"""ROS-free numerics of the paper: plant, sealed controller, network, scenarios (no rclpy)."""
