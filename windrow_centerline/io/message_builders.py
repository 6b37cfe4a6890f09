"""The ROS messages this package writes, built one way for any message classes: rclpy's generated
ones (the node publishes them, see ros/rclpy_messages.py) or a rosbags typestore's (the bags it writes,
see bagwrite.py). Every field is given, as the typestore's classes require.
"""

from __future__ import annotations

import functools
from typing import Any, Callable, Sequence

import numpy as np

from windrow_centerline.choices import ForwardAxis
from windrow_centerline.geometry import rpy_from_rotation, yaw_quaternion
from windrow_centerline.io.cloud import XYZ_FIELDS, XYZ_POINT_STEP, CloudLayout, encode_xyz
from windrow_centerline.io.urdf import UrdfTree

Message = Any  # an instance of whichever message class the types give

# One colour per sensor, in the order of the node's `sensors` parameter.
SENSOR_COLOURS = ((0.0, 1.0, 1.0), (1.0, 0.55, 0.0), (0.6, 1.0, 0.2), (1.0, 0.2, 0.8))
_MARKER_KINDS = (('centerline', 4, 0.1), ('points', 7, 0.2))  # ns suffix, Marker.LINE_STRIP / SPHERE_LIST, width
_MARKER_ADD, _MARKER_DELETE = 0, 2
# The reference node's ns of its line strip and sphere list (ids 0 and 1, as ours).
REFERENCE_MARKER_NAMESPACES = ('windrow_centerline_centroid', 'windrow_points_centroid')


class MessageTypes:
    """Message classes by ROS name ('nav_msgs/msg/Path'), and how a uint8[] field takes bytes."""

    def __init__(self, lookup: Callable[[str], type], byte_array: Callable[[bytes], Any]) -> None:
        self._lookup = functools.lru_cache(maxsize=None)(lookup)
        self.byte_array = byte_array

    def __call__(self, name: str) -> type:
        return self._lookup(name)


def time(types: MessageTypes, sec: int, nanosec: int) -> Message:
    return types('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)


def time_at(types: MessageTypes, seconds: float) -> Message:
    """A Time from seconds (to the nearest nanosecond)."""
    sec = int(np.floor(seconds))
    return time(types, sec, int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def header(types: MessageTypes, stamp: Message, frame_id: str) -> Message:
    return types('std_msgs/msg/Header')(stamp=stamp, frame_id=frame_id)


def header_at(types: MessageTypes, seconds: float, frame_id: str) -> Message:
    return header(types, time_at(types, seconds), frame_id)


def _point(types: MessageTypes, x: float, y: float, z: float) -> Message:
    return types('geometry_msgs/msg/Point')(x=x, y=y, z=z)


def _pose(types: MessageTypes, xyz: Sequence[float], quaternion: Sequence[float]) -> Message:
    qx, qy, qz, qw = quaternion
    return types('geometry_msgs/msg/Pose')(position=_point(types, *xyz),
                                           orientation=types('geometry_msgs/msg/Quaternion')(x=qx, y=qy, z=qz, w=qw))


def odometry(types: MessageTypes, stamped: Message, child_frame_id: str, xyz: Sequence[float], yaw: float,
             position_sigma: float, yaw_sigma: float) -> Message:
    """nav_msgs/Odometry: ``child_frame_id``'s pose turned by ``yaw`` about z (no twist), with a
    diagonal covariance of those sigmas (roll and pitch not known: a large variance)."""
    pose_covariance = np.diag([position_sigma ** 2] * 3 + [1e6, 1e6, yaw_sigma ** 2]).ravel()
    return types('nav_msgs/msg/Odometry')(
        header=stamped, child_frame_id=child_frame_id,
        pose=types('geometry_msgs/msg/PoseWithCovariance')(
            pose=_pose(types, xyz, yaw_quaternion(np.array([yaw]))[0].tolist()), covariance=pose_covariance),
        twist=types('geometry_msgs/msg/TwistWithCovariance')(
            twist=types('geometry_msgs/msg/Twist')(linear=types('geometry_msgs/msg/Vector3')(x=0.0, y=0.0, z=0.0),
                                                   angular=types('geometry_msgs/msg/Vector3')(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36)))


# sensor_msgs/NavSatStatus: a fix with differential (RTK) corrections; GPS; a diagonal covariance
NAV_SAT_GBAS_FIX, NAV_SAT_NO_FIX, NAV_SAT_SERVICE_GPS, NAV_SAT_COVARIANCE_DIAGONAL = 2, -1, 1, 2


def nav_sat_fix(types: MessageTypes, stamped: Message, latitude: float, longitude: float, altitude: float,
                sigma: float, status: int = NAV_SAT_GBAS_FIX) -> Message:
    """sensor_msgs/NavSatFix (degrees, metres above the ellipsoid), each axis ``sigma`` [m]."""
    return types('sensor_msgs/msg/NavSatFix')(
        header=stamped, status=types('sensor_msgs/msg/NavSatStatus')(status=status, service=NAV_SAT_SERVICE_GPS),
        latitude=latitude, longitude=longitude, altitude=altitude,
        position_covariance=np.diag([sigma ** 2] * 3).ravel(), position_covariance_type=NAV_SAT_COVARIANCE_DIAGONAL)


def imu_heading(types: MessageTypes, stamped: Message, yaw: float, yaw_sigma: float) -> Message:
    """sensor_msgs/Imu with its orientation only (turned by ``yaw`` about z); the rates and
    accelerations not given (covariance -1, as REP-145 says)."""
    unknown = np.array([-1.0] + [0.0] * 8)
    vector = types('geometry_msgs/msg/Vector3')
    return types('sensor_msgs/msg/Imu')(
        header=stamped,
        orientation=types('geometry_msgs/msg/Quaternion')(**dict(zip('xyzw', yaw_quaternion(np.array([yaw]))[0].tolist()))),
        orientation_covariance=np.diag([1e6, 1e6, yaw_sigma ** 2]).ravel(),
        angular_velocity=vector(x=0.0, y=0.0, z=0.0), angular_velocity_covariance=unknown,
        linear_acceleration=vector(x=0.0, y=0.0, z=0.0), linear_acceleration_covariance=unknown)


def line_yaw(points: np.ndarray, forward_axis: str = 'y') -> np.ndarray:
    """Heading of a line at each of its points in the ground plane (from the neighbours); a
    single point faces forward."""
    if points.shape[0] < 2:
        return np.full(points.shape[0], np.pi / 2 if forward_axis == ForwardAxis.Y else 0.0)
    # np.gradient's numbers (central differences inside, one-sided at the ends) for both axes at
    # once, without its wrapper: the node turns three Paths a cloud
    plane = points[:, :2]
    step = np.empty(plane.shape)
    step[1:-1] = (plane[2:] - plane[:-2]) / 2.0
    step[0], step[-1] = plane[1] - plane[0], plane[-1] - plane[-2]
    return np.arctan2(step[:, 1], step[:, 0])


def path_orientations(points: np.ndarray, forward_axis: str = 'y') -> np.ndarray:
    """(K, 4) quaternions (x, y, z, w) of a Path's poses (K, 3): each along the line."""
    return yaw_quaternion(line_yaw(points, forward_axis))


def path(types: MessageTypes, points: np.ndarray, stamped: Message, forward_axis: str = 'y') -> Message:
    """nav_msgs/Path, one pose per point (K, 3), each oriented along the line; ``stamped``: the
    header (io.cdr.serialized_path makes the same message as bytes)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    quaternions = path_orientations(points, forward_axis)
    pose_stamped = types('geometry_msgs/msg/PoseStamped')
    poses = [pose_stamped(header=stamped, pose=_pose(types, xyz, q))
             for xyz, q in zip(points.tolist(), quaternions.tolist())]
    return types('nav_msgs/msg/Path')(header=stamped, poses=poses)


def pose_array(types: MessageTypes, points: np.ndarray, stamped: Message) -> Message:
    """geometry_msgs/PoseArray, one pose per point (K, 3) with the identity orientation (the
    reference node's centerline)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return types('geometry_msgs/msg/PoseArray')(
        header=stamped, poses=[_pose(types, xyz, (0.0, 0.0, 0.0, 1.0)) for xyz in points.tolist()])


def pose_at(types: MessageTypes, stamped: Message, xyz: Sequence[float], yaw: float) -> Message:
    """geometry_msgs/PoseStamped at ``xyz``, turned by ``yaw`` about z."""
    return types('geometry_msgs/msg/PoseStamped')(
        header=stamped, pose=_pose(types, xyz, yaw_quaternion(np.array([yaw]))[0].tolist()))


def point_cloud(types: MessageTypes, layout: CloudLayout, data: bytes, stamped: Message,
                is_dense: bool = False) -> Message:
    """sensor_msgs/PointCloud2 of ``layout`` with ``data`` (bytes, given as they are)."""
    field = types('sensor_msgs/msg/PointField')
    return types('sensor_msgs/msg/PointCloud2')(
        header=stamped, height=layout.height, width=layout.width,
        fields=[field(name=f.name, offset=f.offset, datatype=f.datatype, count=f.count) for f in layout.fields],
        is_bigendian=layout.is_bigendian, point_step=layout.point_step, row_step=layout.row_step,
        data=types.byte_array(data), is_dense=is_dense)


def xyz_cloud(types: MessageTypes, points: np.ndarray, stamped: Message) -> Message:
    """An unorganized x y z float32 PointCloud2 of (P, 3) points."""
    count = int(points.shape[0])
    layout = CloudLayout(XYZ_FIELDS, XYZ_POINT_STEP, XYZ_POINT_STEP * count, height=1, width=count)
    return point_cloud(types, layout, encode_xyz(points), stamped, is_dense=True)


def centerline_markers(types: MessageTypes, sensor: str, colour_index: int, points: np.ndarray, stamped: Message,
                       lifetime: float, namespaces: tuple[str, ...] | None = None) -> list[Message]:
    """A line strip (ns ``<sensor>/centerline``) and a sphere list (``<sensor>/points``) of one
    sensor's line (K, 3); DELETE markers where it has too few points for one. ``namespaces``:
    other ns names for the two (the reference node's, REFERENCE_MARKER_NAMESPACES)."""
    red, green, blue = SENSOR_COLOURS[colour_index % len(SENSOR_COLOURS)]
    if namespaces is None:
        namespaces = tuple(f'{sensor}/{suffix}' for suffix, _, _ in _MARKER_KINDS)
    point_list = [_point(types, x, y, z) for x, y, z in np.asarray(points, dtype=np.float64).reshape(-1, 3).tolist()]
    whole = int(lifetime)
    vector = types('geometry_msgs/msg/Vector3')
    markers = []
    for marker_id, ((suffix, kind, width), ns) in enumerate(zip(_MARKER_KINDS, namespaces)):
        shown = len(point_list) >= (2 if suffix == 'centerline' else 1)
        across = width if suffix == 'points' else 0.0  # a sphere's size on all axes, a line's width on x
        markers.append(types('visualization_msgs/msg/Marker')(
            header=stamped, ns=ns, id=marker_id, type=kind,
            action=_MARKER_ADD if shown else _MARKER_DELETE,
            pose=_pose(types, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
            scale=vector(x=width, y=across, z=across),
            color=types('std_msgs/msg/ColorRGBA')(r=red, g=green, b=blue, a=0.9),
            lifetime=types('builtin_interfaces/msg/Duration')(sec=whole, nanosec=int(round((lifetime - whole) * 1e9))),
            frame_locked=False, points=point_list if shown else [], colors=[], texture_resource='',
            texture=types('sensor_msgs/msg/CompressedImage')(header=stamped, format='', data=types.byte_array(b'')),
            uv_coordinates=[], text='', mesh_resource='',
            mesh_file=types('visualization_msgs/msg/MeshFile')(filename='', data=types.byte_array(b'')),
            mesh_use_embedded_materials=False))
    return markers


def marker_array(types: MessageTypes, markers: list[Message]) -> Message:
    return types('visualization_msgs/msg/MarkerArray')(markers=markers)


def _quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix, via its rpy (URDF convention)."""
    roll, pitch, yaw = rpy_from_rotation(rotation)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return (float(sr * cp * cy - cr * sp * sy), float(cr * sp * cy + sr * cp * sy),
            float(cr * cp * sy - sr * sp * cy), float(cr * cp * cy + sr * sp * sy))


def tf_static(types: MessageTypes, tree: UrdfTree, seconds: float) -> Message:
    """Every joint of the URDF as a static transform (parent -> child), as robot_state_publisher."""
    transforms = []
    for joint in tree.parent_joint.values():
        x, y, z = joint.origin.translation.tolist()
        qx, qy, qz, qw = _quaternion(joint.origin.rotation)
        transforms.append(types('geometry_msgs/msg/TransformStamped')(
            header=header_at(types, seconds, joint.parent), child_frame_id=joint.child,
            transform=types('geometry_msgs/msg/Transform')(
                translation=types('geometry_msgs/msg/Vector3')(x=x, y=y, z=z),
                rotation=types('geometry_msgs/msg/Quaternion')(x=qx, y=qy, z=qz, w=qw))))
    return types('tf2_msgs/msg/TFMessage')(transforms=transforms)


def float64(types: MessageTypes, value: float) -> Message:
    return types('std_msgs/msg/Float64')(data=float(value))


def string(types: MessageTypes, text: str) -> Message:
    return types('std_msgs/msg/String')(data=text)
