"""The node's inputs: the clouds' QoS from the parameters, a raw subscription per sensor that hands
on_cloud the sensor's name, and the warm-up (a fake node: no DDS)."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from fake_node import FakeNode
import numpy as np
import pytest
from rclpy.qos import QoSReliabilityPolicy

from windrow_centerline.detection.detector import detect
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.ros import compat, inputs
from windrow_centerline.ros.monitor import SensorMonitor
from windrow_centerline.settings import DetectorSettings


def test_the_qos_follows_the_parameters():
    assert inputs.cloud_qos({'qos_reliability': 'best_effort', 'qos_depth': 3}).reliability == \
        QoSReliabilityPolicy.BEST_EFFORT
    reliable = inputs.cloud_qos({'qos_reliability': 'reliable', 'qos_depth': 7})
    assert reliable.reliability == QoSReliabilityPolicy.RELIABLE and reliable.depth == 7


@pytest.mark.parametrize('humble', [False, True], ids=['this rclpy', 'as on Humble'])
def test_each_sensor_subscription_hands_on_its_name(monkeypatch, humble):
    if humble:
        monkeypatch.setenv(compat.SIMULATE_HUMBLE, '1')
    else:
        monkeypatch.delenv(compat.SIMULATE_HUMBLE, raising=False)
    node, got = FakeNode(), []
    monitors = {'ouster': SensorMonitor(), 'zed': SensorMonitor()}
    settings = DetectorSettings(stereo_sensors=('zed',))
    inputs.subscribe_clouds(node, {'ouster': '/ouster/points', 'zed': '/zed/cloud'}, inputs.cloud_qos(
        {'qos_reliability': 'best_effort', 'qos_depth': 1}), settings, monitors, lambda *call: got.append(call))
    for topic in ('/ouster/points', '/zed/cloud'):
        _, callback, _ = node.subscriptions[topic]
        callback(b'raw') if humble else callback(b'raw', {'publication_sequence_number': 1})
    info = None if humble else {'publication_sequence_number': 1}
    assert got == [('ouster', b'raw', info), ('zed', b'raw', info)]
    assert monitors['zed'].message_info is not humble
    said = node.logger.said('info')
    assert said[0].startswith('ouster: listening on /ouster/points (LiDAR') and 'zed: listening on /zed/cloud (stereo' in said[1]


def test_a_stereo_rig_alone_is_told_lidar_rows_works_as_grid_slope():
    node = FakeNode()
    inputs.subscribe_clouds(node, {'zed': '/zed/cloud'}, inputs.cloud_qos({'qos_reliability': 'reliable', 'qos_depth': 1}),
                            DetectorSettings(stereo_sensors=('zed',)), {'zed': SensorMonitor()}, lambda *call: None)
    assert 'no LiDAR among the sensors: lidar_rows works as grid_slope' in node.logger.said('info')


def test_the_warm_up_cloud_gives_a_line_down_the_middle():
    settings = DetectorSettings()
    line = detect(inputs.warm_up_cloud(settings), RigidTransform.identity(), settings).centerline
    assert len(line) >= settings.forward_cells - 1 and np.abs(line.lateral).max() < 0.05
    inputs.warm_up(settings, Time(sec=1), 'base_link')  # runs the builders; publishes nothing
