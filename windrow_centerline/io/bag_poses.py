"""The vehicle's pose from a bag, as a PoseTrack: from nav_msgs/Odometry, geometry_msgs/PoseStamped
or PoseWithCovarianceStamped, /tf (the transforms to base_link), or sensor_msgs/NavSatFix with the
heading from a sensor_msgs/Imu or, while moving, from the track.

A NavSatFix is turned into east-north-up of the first fix (pymap3d, WGS84). The poses are taken as
base_link's: a receiver's lever arm is not applied, and an Imu's orientation is taken as
base_link's. Poses are read in full (tens of bytes each: an hour at 20 Hz is a few MB).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d

from windrow_centerline.errors import WindrowError
from windrow_centerline.io.bagread import open_reader, raw_messages
from windrow_centerline.poses import Datum, PoseTrack, frame_yaw_of_heading, quaternion_yaw

ODOMETRY, POSE, POSE_COVARIANCE = 'nav_msgs/msg/Odometry', 'geometry_msgs/msg/PoseStamped', 'geometry_msgs/msg/PoseWithCovarianceStamped'
FIX, IMU, TF = 'sensor_msgs/msg/NavSatFix', 'sensor_msgs/msg/Imu', 'tf2_msgs/msg/TFMessage'
# Found by type in this order when no topic is given: an INS's odometry carries its heading.
POSE_TYPES = (ODOMETRY, POSE_COVARIANCE, POSE, FIX, TF)
TF_TOPIC = '/tf'
# The simulator's true pose is never taken for a measured one (it is named to be, with --pose-topic).
_TRUTH_PREFIX = '/ground_truth/'
# sensor_msgs/NavSatStatus.status below this: no fix
_STATUS_FIX = 0
# The track's heading is taken over this much travel, and only while moving at least this fast.
HEADING_BASE = 0.5  # [m]
MIN_SPEED = 0.3  # [m/s]


class PoseError(WindrowError):
    """A bag without a usable pose."""


@dataclass(frozen=True)
class PoseSource:
    topic: str
    msgtype: str


def find_pose_source(connections: list, pose_topic: str | None) -> PoseSource:
    """The pose topic to read: ``pose_topic`` (of one of POSE_TYPES), else the first type of
    POSE_TYPES the bag has (alphabetically first of its topics)."""
    types_of = {c.topic: c.msgtype for c in connections}
    looked_for = ', '.join(POSE_TYPES[:-1]) + f' or {TF} on {TF_TOPIC}'
    if pose_topic is not None:
        if pose_topic not in types_of:
            msg = f'the bag has no topic {pose_topic} (its topics: {", ".join(sorted(types_of)) or "none"})'
            raise PoseError(msg)
        if types_of[pose_topic] not in POSE_TYPES:
            msg = f'{pose_topic} is {types_of[pose_topic]}, not a pose: give a topic of {looked_for}'
            raise PoseError(msg)
        return PoseSource(pose_topic, types_of[pose_topic])
    for msgtype in POSE_TYPES:
        found = sorted(t for t, kind in types_of.items() if kind == msgtype and (kind != TF or t == TF_TOPIC)
                       and not t.startswith(_TRUTH_PREFIX))
        if found:
            return PoseSource(found[0], msgtype)
    msg = (f'the bag has no pose: looked for {looked_for} (its topics: '
           f'{", ".join(f"{t} ({k})" for t, k in sorted(types_of.items())) or "none"}); '
           'record the GNSS/INS (the Novatel driver\'s /novatel/oem7/odom, or /fix with /imu/data) with the clouds')
    raise PoseError(msg)


def _stamp(message: Any) -> float:
    return message.header.stamp.sec + message.header.stamp.nanosec * 1e-9


def _pose_rows(reader: Any, source: PoseSource, target_frame: str) -> tuple[list[tuple[float, ...]], str]:
    """(stamp, x, y, z, yaw) per message of a pose topic, and the frame they are in."""
    rows: list[tuple[float, ...]] = []
    frame = ''
    connections = [c for c in reader.connections if c.topic == source.topic]
    for _, _, raw in raw_messages(reader, connections):
        message = reader.deserialize(raw, source.msgtype)
        if source.msgtype == TF:
            for transform in message.transforms:
                if transform.child_frame_id.lstrip('/') == target_frame:
                    t, q = transform.transform.translation, transform.transform.rotation
                    rows.append((_stamp(transform), t.x, t.y, t.z, float(quaternion_yaw(q.x, q.y, q.z, q.w))))
                    frame = transform.header.frame_id
            continue
        pose = message.pose.pose if source.msgtype in (ODOMETRY, POSE_COVARIANCE) else message.pose
        p, q = pose.position, pose.orientation
        rows.append((_stamp(message), p.x, p.y, p.z, float(quaternion_yaw(q.x, q.y, q.z, q.w))))
        frame = message.header.frame_id
    return rows, frame


def _fix_rows(reader: Any, source: PoseSource) -> tuple[list[tuple[float, float, float, float]], dict[str, int]]:
    """(stamp, latitude, longitude, altitude) per NavSatFix with a fix; the others counted by why."""
    rows: list[tuple[float, float, float, float]] = []
    skipped: dict[str, int] = {}
    connections = [c for c in reader.connections if c.topic == source.topic]
    for _, _, raw in raw_messages(reader, connections):
        message = reader.deserialize(raw, FIX)
        values = (message.latitude, message.longitude, message.altitude)
        if message.status.status < _STATUS_FIX:
            skipped['NavSatFix without a fix'] = skipped.get('NavSatFix without a fix', 0) + 1
        elif not all(math.isfinite(v) for v in values):
            skipped['NavSatFix not a number'] = skipped.get('NavSatFix not a number', 0) + 1
        else:
            rows.append((_stamp(message), *values))
    return rows, skipped


def _track_heading(times: np.ndarray, east: np.ndarray, north: np.ndarray) -> np.ndarray:
    """The direction of travel at each fix, over HEADING_BASE of travel around it; NaN while slower
    than MIN_SPEED (standing, the heading of a track is noise)."""
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(east), np.diff(north)))])
    ahead = np.clip(np.searchsorted(travelled, travelled + HEADING_BASE / 2), 0, times.size - 1)
    behind = np.clip(np.searchsorted(travelled, travelled - HEADING_BASE / 2, side='right') - 1, 0, times.size - 1)
    span = times[ahead] - times[behind]
    speed = np.divide(travelled[ahead] - travelled[behind], span, out=np.zeros(times.size), where=span > 0)
    heading = np.arctan2(north[ahead] - north[behind], east[ahead] - east[behind])
    return np.where((speed >= MIN_SPEED) & (ahead > behind), heading, np.nan)


def read_pose_track(bag: str | Path, pose_topic: str | None = None, heading_topic: str | None = None,
                    forward_axis: str = 'y', target_frame: str = 'base_link') -> PoseTrack:
    """The bag's vehicle pose (see the module); PoseError names what it looked for when there is none."""
    with open_reader(bag) as reader:
        source = find_pose_source(list(reader.connections), pose_topic)
        label = f'{source.topic} ({source.msgtype})'
        if source.msgtype != FIX:
            rows, frame = _pose_rows(reader, source, target_frame)
            if not rows:
                what = f'no transform to {target_frame}' if source.msgtype == TF else 'no messages'
                msg = f'{label} has {what}'
                raise PoseError(msg)
            return _track(np.array(rows), frame or 'odom', label, None, {})
        fixes, skipped = _fix_rows(reader, source)
        if len(fixes) < 2:
            msg = f'{label} has {len(fixes)} fixes' + (f' ({_counted(skipped)})' if skipped else '')
            raise PoseError(msg)
        fix = np.array(fixes)
        datum = Datum(float(fix[0, 1]), float(fix[0, 2]), float(fix[0, 3]))
        east, north, up = pymap3d.geodetic2enu(fix[:, 1], fix[:, 2], fix[:, 3], datum.latitude, datum.longitude,
                                               datum.altitude)
        imu = [c for c in reader.connections if (c.topic == heading_topic if heading_topic else c.msgtype == IMU)]
        if imu:
            label += f', heading from {imu[0].topic} ({IMU})'
            heading_rows = [_imu_row(reader.deserialize(raw, IMU)) for _, _, raw in raw_messages(reader, imu[:1])]
            yaw = _imu_yaw(np.array(heading_rows).reshape(-1, 2), fix[:, 0])
        else:
            label += ', heading from the track while moving'
            yaw = frame_yaw_of_heading(_track_heading(fix[:, 0], east, north), forward_axis)
        rows_known = np.isfinite(yaw)
        if not rows_known.all():
            why = 'NavSatFix without a heading (no Imu near it)' if imu else 'NavSatFix while standing (no heading)'
            skipped[why] = int(np.count_nonzero(~rows_known))
        table = np.column_stack([fix[:, 0], east, north, up, yaw])[rows_known]
        if table.shape[0] < 2:
            msg = f'{label}: fewer than two fixes with a heading ({_counted(skipped)})'
            raise PoseError(msg)
        return _track(table, 'enu', label, datum, skipped)


def _imu_row(message: Any) -> tuple[float, float]:
    """(stamp, yaw) of a sensor_msgs/Imu."""
    q = message.orientation
    return _stamp(message), float(quaternion_yaw(q.x, q.y, q.z, q.w))


def _imu_yaw(heading: np.ndarray, times: np.ndarray, max_gap: float = 0.5) -> np.ndarray:
    """The Imu's yaw at each fix time, linear between its samples (unwrapped); NaN where none is near."""
    if heading.shape[0] == 0:
        return np.full(times.size, np.nan)
    order = np.argsort(heading[:, 0], kind='stable')
    at, yaw = heading[order, 0], np.unwrap(heading[order, 1])
    out = np.interp(times, at, yaw)
    nearest = np.abs(at[np.clip(np.searchsorted(at, times), 0, at.size - 1)] - times)
    before = np.abs(at[np.clip(np.searchsorted(at, times) - 1, 0, at.size - 1)] - times)
    return np.where(np.minimum(nearest, before) <= max_gap, out, np.nan)


def _track(rows: np.ndarray, frame: str, source: str, datum: Datum | None, skipped: dict[str, int]) -> PoseTrack:
    """A PoseTrack from (stamp, x, y, z, yaw) rows in any order; repeated stamps keep the first."""
    rows = rows[np.argsort(rows[:, 0], kind='stable')]
    unique = np.concatenate([[True], np.diff(rows[:, 0]) > 0])
    if not unique.all():
        skipped = {**skipped, 'repeated stamp': int(np.count_nonzero(~unique))}
    rows = rows[unique]
    return PoseTrack(rows[:, 0], rows[:, 1:4], np.unwrap(rows[:, 4]), frame, source, datum, skipped)


def _counted(skipped: dict[str, int]) -> str:
    return ', '.join(f'{count} {why}' for why, count in skipped.items())
