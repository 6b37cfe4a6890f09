"""ROS 2 glue around the core (rclpy), what the node runs on: the node's wiring and its parts
(parameters, rig, outputs, diagnostics), the rclpy messages, the loopback DDS settings."""
