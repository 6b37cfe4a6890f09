"""ROS 2 glue around the numpy core: node, message builders, command-line tools."""
