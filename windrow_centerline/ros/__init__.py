"""ROS 2 glue around the core (rclpy): the node, its message builders and diagnostics monitor,
bag replay through DDS, the loopback DDS settings, a harness for tests and tools."""
