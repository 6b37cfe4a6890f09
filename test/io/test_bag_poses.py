"""The vehicle's pose read from a bag (io/bag_poses.py): each message kind, found by type, and the bad
inputs named. Each test writes a real bag."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest

from windrow_centerline.io import bagwrite
from windrow_centerline.io import message_builders as messages
from windrow_centerline.io.bag_poses import PoseError, read_pose_track

TYPES = bagwrite.TYPES
DATUM = (51.34, 12.37, 150.0)
TIMES = np.arange(0.0, 5.0, 0.1) + 1_754_042_400.0
SPEED = 2.0  # [m/s] north, base_link y forward (its x east: yaw 0)


def _position(index: int) -> tuple[float, float, float]:
    return 0.3, SPEED * (TIMES[index] - TIMES[0]), 0.0


def write_bag(path: Path, kinds: tuple[str, ...], no_fix: tuple[int, ...] = ()) -> Path:
    with bagwrite.open_bag(path, 'mcap') as bag:
        topics = {'odometry': ('/odom', 'nav_msgs/msg/Odometry'), 'fix': ('/fix', 'sensor_msgs/msg/NavSatFix'),
                  'imu': ('/imu/data', 'sensor_msgs/msg/Imu'), 'pose': ('/pose', 'geometry_msgs/msg/PoseStamped'),
                  'tf': ('/tf', 'tf2_msgs/msg/TFMessage'), 'string': ('/note', 'std_msgs/msg/String')}
        for kind in kinds:
            bag.add(*topics[kind], bagwrite.qos(True, 10))
        for index, stamp in enumerate(TIMES):
            recorded = int(stamp * 1e9) + 1000
            xyz = _position(index)
            stamped = messages.header_at(TYPES, float(stamp), 'odom')
            if 'odometry' in kinds:
                bag.write('/odom', recorded, messages.odometry(TYPES, stamped, 'base_link', xyz, 0.1, 0.01, 0.002))
            if 'pose' in kinds:
                bag.write('/pose', recorded, messages.pose_at(TYPES, stamped, xyz, 0.1))
            if 'tf' in kinds:
                transform = TYPES('geometry_msgs/msg/TransformStamped')(
                    header=stamped, child_frame_id='base_link', transform=TYPES('geometry_msgs/msg/Transform')(
                        translation=TYPES('geometry_msgs/msg/Vector3')(x=xyz[0], y=xyz[1], z=xyz[2]),
                        rotation=TYPES('geometry_msgs/msg/Quaternion')(x=0.0, y=0.0, z=math.sin(0.05), w=math.cos(0.05))))
                other = TYPES('geometry_msgs/msg/TransformStamped')(
                    header=stamped, child_frame_id='wheel', transform=transform.transform)
                bag.write('/tf', recorded, TYPES('tf2_msgs/msg/TFMessage')(transforms=[other, transform]))
            if 'fix' in kinds:
                latitude, longitude, altitude = pymap3d.enu2geodetic(*xyz, *DATUM)
                status = messages.NAV_SAT_NO_FIX if index in no_fix else messages.NAV_SAT_GBAS_FIX
                bag.write('/fix', recorded, messages.nav_sat_fix(TYPES, messages.header_at(TYPES, float(stamp), 'gps'),
                                                                 float(latitude), float(longitude), float(altitude), 0.01,
                                                                 status))
            if 'imu' in kinds:
                bag.write('/imu/data', recorded, messages.imu_heading(TYPES, messages.header_at(TYPES, float(stamp), 'imu'),
                                                                      0.1, 0.002))
            if 'string' in kinds:
                bag.write('/note', recorded, messages.string(TYPES, 'hello'))
    return path


@pytest.mark.parametrize('kinds', [('odometry',), ('pose',), ('tf',)])
def test_a_pose_in_a_local_frame(tmp_path, kinds):
    track = read_pose_track(write_bag(tmp_path / 'bag', (*kinds, 'string')))
    assert track.frame == 'odom' and track.datum is None and track.times.size == TIMES.size
    np.testing.assert_allclose(track.position[-1], _position(TIMES.size - 1), atol=1e-9)
    np.testing.assert_allclose(track.yaw, 0.1, atol=1e-9)


def test_an_ins_odometry_is_taken_before_a_fix(tmp_path):
    track = read_pose_track(write_bag(tmp_path / 'bag', ('fix', 'imu', 'odometry')))
    assert track.source == '/odom (nav_msgs/msg/Odometry)'


def test_a_fix_with_an_imu_heading_is_in_east_north_up_of_the_first_fix(tmp_path):
    track = read_pose_track(write_bag(tmp_path / 'bag', ('fix', 'imu')))
    assert track.frame == 'enu' and 'heading from /imu/data' in track.source
    assert track.datum.latitude == pytest.approx(pymap3d.enu2geodetic(0.3, 0.0, 0.0, *DATUM)[0], abs=1e-9)
    np.testing.assert_allclose(track.position[-1], np.subtract(_position(TIMES.size - 1), (0.3, 0.0, 0.0)), atol=1e-4)
    np.testing.assert_allclose(track.yaw, 0.1, atol=1e-9)


def test_a_fix_alone_takes_its_heading_from_the_track_and_skips_what_has_no_fix(tmp_path):
    track = read_pose_track(write_bag(tmp_path / 'bag', ('fix',), no_fix=(10, 11, 12)))
    assert 'heading from the track' in track.source
    assert track.skipped == {'NavSatFix without a fix': 3} and track.times.size == TIMES.size - 3
    # driving north with y forward: base_link's x points east, yaw 0
    np.testing.assert_allclose(track.yaw, 0.0, atol=1e-6)


def test_a_bag_without_a_pose_names_what_was_looked_for(tmp_path):
    bag = write_bag(tmp_path / 'bag', ('string',))
    with pytest.raises(PoseError) as raised:
        read_pose_track(bag)
    text = str(raised.value)
    for kind in ('nav_msgs/msg/Odometry', 'sensor_msgs/msg/NavSatFix', 'geometry_msgs/msg/PoseStamped', 'on /tf'):
        assert kind in text
    assert '/note (std_msgs/msg/String)' in text


def test_a_named_pose_topic_that_is_missing_or_no_pose(tmp_path):
    bag = write_bag(tmp_path / 'bag', ('odometry', 'string'))
    with pytest.raises(PoseError, match='has no topic /gps'):
        read_pose_track(bag, '/gps')
    with pytest.raises(PoseError, match='/note is std_msgs/msg/String, not a pose'):
        read_pose_track(bag, '/note')


def test_a_fix_that_never_had_a_fix(tmp_path):
    bag = write_bag(tmp_path / 'bag', ('fix',), no_fix=tuple(range(TIMES.size)))
    with pytest.raises(PoseError, match=f'has 0 fixes \\({TIMES.size} NavSatFix without a fix\\)'):
        read_pose_track(bag)
