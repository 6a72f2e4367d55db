"""rosbag2-style MCAP files without rclpy: definitions, QoS metadata, writing."""
