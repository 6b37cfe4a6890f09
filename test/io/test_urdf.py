"""Static extrinsics: URDF parsing and transform composition, against hand-computed figures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from windrow_centerline.errors import UrdfError
from windrow_centerline.geometry import RigidTransform, rotation_from_rpy, rpy_from_rotation
from windrow_centerline.io.urdf import load_urdf, parse_urdf, with_joint_origin


def robot(*joints: str, links: str = '') -> str:
    return f'<robot name="r">{links}{"".join(joints)}</robot>'


def joint(name, parent, child, xyz='0 0 0', rpy='0 0 0', kind='fixed'):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/></joint>')


def test_rpy_convention_is_z_y_x():
    # yaw 90 degrees: x axis goes to y.
    np.testing.assert_allclose(rotation_from_rpy(0, 0, math.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # pitch 90 degrees: x goes to -z.
    np.testing.assert_allclose(rotation_from_rpy(0, math.pi / 2, 0) @ [1, 0, 0], [0, 0, -1], atol=1e-12)
    # roll 90 degrees: y goes to z.
    np.testing.assert_allclose(rotation_from_rpy(math.pi / 2, 0, 0) @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    roll, pitch, yaw = 0.1, -0.4, 2.0
    rx = rotation_from_rpy(roll, 0, 0)
    ry = rotation_from_rpy(0, pitch, 0)
    rz = rotation_from_rpy(0, 0, yaw)
    np.testing.assert_allclose(rotation_from_rpy(roll, pitch, yaw), rz @ ry @ rx, atol=1e-12)
    np.testing.assert_allclose(rpy_from_rotation(rotation_from_rpy(roll, pitch, yaw)), (roll, pitch, yaw))


def test_chain_both_directions_and_siblings():
    tree = parse_urdf(robot(
        joint('a', 'base', 'arm', xyz='1 0 0', rpy='0 0 1.5707963267948966'),
        joint('b', 'arm', 'tool', xyz='0 2 0'),
        joint('c', 'base', 'cam', xyz='0 0 3', rpy='0 1.5707963267948966 0')))
    # tool origin: base + (1,0,0) + Rz(90)(0,2,0) = (1 - 2, 0, 0)
    tool = tree.transform('base', 'tool')
    np.testing.assert_allclose(tool.apply(np.zeros(3)), [-1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(tool.apply(np.array([1.0, 0, 0])), [-1, 1, 0], atol=1e-12)
    back = tree.transform('tool', 'base')
    np.testing.assert_allclose(back.apply(np.array([-1.0, 1, 0])), [1, 0, 0], atol=1e-12)
    # sibling: a point 1 m along cam's x is straight below cam, at z = 2 in base.
    in_tool = tree.transform('tool', 'cam').apply(np.array([1.0, 0, 0]))
    np.testing.assert_allclose(tool.apply(in_tool), [0, 0, 2], atol=1e-12)
    assert tree.transform('arm', 'arm').is_identity()


def test_non_fixed_joints_are_taken_at_zero():
    tree = parse_urdf(robot(joint('j', 'a', 'b', xyz='0 0 1', kind='revolute')))
    np.testing.assert_allclose(tree.transform('a', 'b').translation, [0, 0, 1])


def test_unknown_frame_names_close_matches():
    tree = parse_urdf(robot(joint('j', 'base_link', 'os_sensor')))
    with pytest.raises(UrdfError, match=r"frame 'os_sensr' is not in the URDF .*did you mean 'os_sensor'"):
        tree.transform('base_link', 'os_sensr')


def test_no_path_between_two_trees():
    tree = parse_urdf(robot(joint('j', 'a', 'b'), joint('k', 'c', 'd')))
    with pytest.raises(UrdfError, match="no path from 'd' to 'b'"):
        tree.transform('b', 'd')


@pytest.mark.parametrize(('text', 'message'), [
    ('<robot><joint', 'not well-formed XML'),
    ('<model/>', 'root element is <model>'),
    (robot(joint('j', 'a', 'b', xyz='1 2')), "joint 'j' origin xyz must be three finite numbers"),
    (robot(joint('j', 'a', 'b', rpy='0 zero 0')), "joint 'j' origin rpy must be three numbers"),
    (robot(joint('j', 'a', 'b', xyz='nan 0 0')), 'three finite numbers'),
    (robot('<joint name="j"><child link="b"/></joint>'), 'has no <parent link'),
    (robot('<joint type="fixed"><parent link="a"/><child link="b"/></joint>'), 'joint #1 has no name'),
])
def test_malformed_urdf(text, message):
    with pytest.raises(UrdfError, match=message):
        parse_urdf(text, 'test.urdf')


def test_link_with_two_parents_warns_and_the_rest_resolves():
    tree = parse_urdf(robot(
        joint('to_center', 'base_link', 'cam_center', xyz='0 1 0'),
        joint('cam_link_joint', 'base_link', 'cam_link', xyz='0 0 3'),
        joint('cam_link_joint', 'cam_center', 'cam_link', xyz='0 0 -0.015'),
        joint('below', 'cam_link', 'cam_optical')))
    assert any("link 'cam_link' has two parents" in w and "'cam_link_joint'" in w for w in tree.warnings)
    assert any("joint 'cam_link_joint' is defined more than once" in w for w in tree.warnings)
    np.testing.assert_allclose(tree.transform('base_link', 'cam_center').translation, [0, 1, 0])
    for frame in ('cam_link', 'cam_optical'):
        with pytest.raises(UrdfError, match="link 'cam_link' has two parents"):
            tree.transform('base_link', frame)


def test_cycle_is_reported_not_looped():
    tree = parse_urdf(robot(joint('a', 'x', 'y'), joint('b', 'y', 'x'), joint('c', 'base', 'free')))
    assert any('cycle' in w for w in tree.warnings)
    with pytest.raises(UrdfError, match='cycle'):
        tree.transform('base', 'x')
    assert tree.transform('base', 'free').is_identity()


def test_missing_file():
    with pytest.raises(UrdfError, match='cannot read URDF file /nonexistent/rig.urdf'):
        load_urdf('/nonexistent/rig.urdf')


# ----- the real rig files ---------------------------------------------------------------

OS_SENSOR = RigidTransform.from_xyz_rpy((0.10, 0.26, 2.98), (0, -0.812851, -1.570796))
ZED_IN_OS_MSA = RigidTransform.from_xyz_rpy((0.166753, -0.157008, -0.192582), (-0.007683, -0.361936, -3.122481))


@pytest.mark.parametrize('name', ['msa', 'kalibr'])
def test_real_urdfs_parse_and_resolve_the_sensor_frames(real_dir, name):
    tree = load_urdf(real_dir / f'vario700_sensorrig_{name}.urdf')
    ouster = tree.transform('base_link', 'os_sensor')
    np.testing.assert_allclose(ouster.matrix(), OS_SENSOR.matrix(), atol=1e-12)
    zed = tree.transform('base_link', 'zed_left_camera_frame')
    # The ZED sits near the Ouster, above the ground, looking forward and down.
    assert np.linalg.norm(zed.translation - ouster.translation) < 1.0
    assert 2.5 < zed.translation[2] < 3.5
    forward_axis = zed.rotation @ [1, 0, 0]
    assert forward_axis[1] > 0.4 and forward_axis[2] < -0.3


def test_real_msa_new_camera_frame_is_not_the_optical_frame_inverse(real_dir):
    # msa_new hangs zed_left_camera_frame below the optical frame with rpy (pi/2, 0, pi/2), which
    # is not the inverse of the optical joint (-pi/2, 0, -pi/2): the optical axis looks forward
    # and down, but the camera frame's x (its forward) points at the ground. Pinned here so that
    # whoever evaluates that calibration knows its ZED frame is rotated.
    tree = load_urdf(real_dir / 'vario700_sensorrig_msa_new.urdf')
    np.testing.assert_allclose(tree.transform('base_link', 'os_sensor').matrix(), OS_SENSOR.matrix(), atol=1e-12)
    optical_axis = tree.transform('base_link', 'zed_left_camera_optical_frame').rotation @ [0, 0, 1]
    assert optical_axis[1] > 0.8 and optical_axis[2] < -0.4
    camera_x = tree.transform('base_link', 'zed_left_camera_frame').rotation @ [1, 0, 0]
    assert camera_x[2] < -0.8


def test_real_msa_chain_matches_hand_composition(real_dir):
    tree = load_urdf(real_dir / 'vario700_sensorrig_msa.urdf')
    expected = OS_SENSOR @ ZED_IN_OS_MSA
    np.testing.assert_allclose(tree.transform('base_link', 'zed_left_camera_frame').matrix(), expected.matrix(),
                               atol=1e-12)
    # Either direction, and through os_sensor -> os_lidar (z + 0.038195 in the sensor frame).
    np.testing.assert_allclose(tree.transform('zed_left_camera_frame', 'base_link').matrix(),
                               expected.inverse().matrix(), atol=1e-12)
    lidar = tree.transform('base_link', 'os_lidar').translation
    np.testing.assert_allclose(lidar, OS_SENSOR.apply(np.array([0, 0, 0.038195])), atol=1e-12)
    assert tree.warnings == []  # the duplicate zed_camera_link_joint there is inside a comment


def test_packaged_urdf_has_the_msa_figures(repo, real_dir):
    ours = load_urdf(repo / 'config' / 'vario700_sensorrig.urdf')
    theirs = load_urdf(real_dir / 'vario700_sensorrig_msa.urdf')
    for frame in ('os_sensor', 'zed_left_camera_frame'):
        np.testing.assert_allclose(ours.transform('base_link', frame).matrix(),
                                   theirs.transform('base_link', frame).matrix(), atol=1e-12)


def test_a_joint_origin_is_rewritten_in_place_and_nothing_else():
    # CRLF lines, a commented-out joint of the same name and a commented origin inside the joint stay
    # as they are; the new origin resolves to the transform given
    text = ('<robot name="r">\r\n  <!-- <joint name="cam"><origin xyz="9 9 9"/></joint> -->\r\n'
            '  <joint name="cam" type="fixed">\r\n    <!-- <origin xyz="8 8 8" rpy="0 0 0"/> -->\r\n'
            '    <parent link="base"/><child link="c"/>\r\n    <origin rpy="0 0 0.1"  xyz="1 2 3"/>\r\n'
            '  </joint>\r\n  <joint name="other" type="fixed"><parent link="base"/><child link="o"/></joint>\r\n</robot>\r\n')
    origin = RigidTransform.from_xyz_rpy((0.5, -0.25, 2.0), (0.01, -0.02, 0.03))
    out = with_joint_origin(text, 'cam', origin)
    changed = [(a, b) for a, b in zip(text.split('\r\n'), out.split('\r\n')) if a != b]
    assert changed == [('    <origin rpy="0 0 0.1"  xyz="1 2 3"/>',
                        '    <origin rpy="0.010000 -0.020000 0.030000"  xyz="0.500000 -0.250000 2.000000"/>')]
    resolved = parse_urdf(out).transform('base', 'c')
    np.testing.assert_allclose(resolved.matrix(), origin.matrix(), atol=1e-6)
    # a joint without an origin gets one; one missing or repeated is refused by name
    added = with_joint_origin(text, 'other', origin)
    np.testing.assert_allclose(parse_urdf(added).transform('base', 'o').matrix(), origin.matrix(), atol=1e-6)
    with pytest.raises(UrdfError, match="joint 'nope' is not in"):
        with_joint_origin(text, 'nope', origin)
    with pytest.raises(UrdfError, match="joint 'cam' is defined 2 times"):
        with_joint_origin(text.replace('<joint name="other"', '<joint name="cam"'), 'cam', origin)
