"""The generated params file read by ROS's own parser (rcl's, as --params-file is): every value as written."""

from __future__ import annotations

import pytest

from windrow_centerline import params, topics

pytest.importorskip('rclpy', reason='the ROS wheels are not installed in this environment (the core-only one)')

# Strings a plain YAML scalar would turn into a bool, a double, an integer or null.
TRICKY = {'target_frame': 'on', 'odometry_topic': '1e3', 'urdf_file': 'yes', 'robot_description': '',
          'stereo_sensors': ['0x10', 'true', "it's", 'a: b', '12']}


def test_ros_reads_every_value_of_the_params_file_as_written(tmp_path):
    import rclpy  # noqa: PLC0415
    from rclpy.context import Context  # noqa: PLC0415
    from rclpy.node import Node  # noqa: PLC0415

    path = tmp_path / 'tricky.yaml'
    path.write_text(params.params_yaml(TRICKY))
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
    try:
        node = Node(topics.NODE_NAME, context=context, automatically_declare_parameters_from_overrides=True)
        read = {name: node.get_parameter(name).value for name in TRICKY}
        doubles = {spec.name: node.get_parameter(spec.name).value for spec in params.PARAMETERS
                   if spec.type == 'double' and spec.group != params.REFERENCE_GROUP}
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert {**read, 'stereo_sensors': list(read['stereo_sensors'])} == TRICKY
    assert all(isinstance(value, float) for value in doubles.values())  # 5.0, never the integer 5
