"""Bag slices: simulated scenarios with ground truth, and the real frames packed as a slice.

They look like the windrow dataset's bags (Zenodo 17486318): the same topics, driver
layouts and rates (Ouster 18.3 Hz, ZED 23.5 Hz), /tf_static and /robot_description from
the rig URDF, recording times a little after the stamps. Simulated slices add the truth
on /ground_truth/centerline (and the edges), one Path per cloud, stamped like that cloud.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
import os
from pathlib import Path
from typing import Callable

import numpy as np
import pymap3d

from windrow_centerline import topics
from windrow_centerline.io import bagwrite
from windrow_centerline.io import message_builders as messages
from windrow_centerline.io.pcd import read_pcd
from windrow_centerline.io.urdf import UrdfTree, parse_urdf
from windrow_centerline.params import DEFAULT_SENSOR_FRAMES
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.sim.gnss import DATUM, GNSS_MODEL, GnssModel, measured_track, sample_times, true_track
from windrow_centerline.sim.render import RenderedFrame, Renderer, ScheduledFrame, frame_schedule
from windrow_centerline.sim.scenarios import Scenario
from windrow_centerline.sim.sensors import OusterModel, ZedModel

# 2025-08-01 10:00 UTC, a summer morning: the clock of the simulated drives.
EPOCH = 1_754_042_400.0
FRAMES = DEFAULT_SENSOR_FRAMES
TOPICS = {'ouster': topics.OUSTER_TOPIC, 'zed': topics.ZED_TOPIC}
# Driver to recorder delay [s] (mean, spread): recording time = stamp + this.
LATENCY = {'ouster': (0.012, 0.002), 'zed': (0.040, 0.005)}
GNSS_LATENCY = 0.005
GNSS_FRAME = 'odom'  # the driver's: east-north-up at the datum (DATUM here)


@dataclass(frozen=True)
class SliceOptions:
    ouster_columns: int = 1024
    ouster_rate: float = 18.3
    zed_rate: float = 23.5
    sensor_clock_offset: float | None = None  # Ouster stamps from its own clock: EPOCH - this
    workers: int = 2
    sensor_off: tuple[tuple[str, float], ...] = ()  # (sensor, seconds into the slice it stops sending)
    raw_zed: bool = False  # the ZED's raw cloud (ZedModel raw), not the dataset's filtered one


_WORKER: dict = {}


def _init_worker(scenario: Scenario, urdf_text: str, options: SliceOptions) -> None:
    """Per process: the renderer, with the rasterized field (the field is static)."""
    models: dict[str, OusterModel | ZedModel] = {'ouster': OusterModel(columns=options.ouster_columns, rate_hz=options.ouster_rate),
              'zed': ZedModel(rate_hz=options.zed_rate, raw=options.raw_zed)}
    _WORKER['renderer'] = Renderer(scenario, models, parse_urdf(urdf_text, 'slice URDF'))


def _render(job: ScheduledFrame, seed: int) -> tuple[ScheduledFrame, RenderedFrame]:
    rng = np.random.default_rng([seed, job.index, 0 if job.sensor == 'ouster' else 1])
    return job, _WORKER['renderer'].render(job.sensor, job.time, rng)


def frame_jobs(seconds: float, options: SliceOptions) -> list[ScheduledFrame]:
    return frame_schedule(seconds, {'ouster': options.ouster_rate, 'zed': options.zed_rate}, dict(options.sensor_off))


def write_scenario_slice(destination: Path, scenario: Scenario, seed: int = 0, fmt: str = 'mcap',
                         urdf_path: Path | None = None, options: SliceOptions = SliceOptions(),
                         progress: Callable[[int, int], None] | None = None) -> dict:
    """Simulate ``scenario`` and write it as a bag at ``destination``; returns a summary."""
    urdf_path = Path(urdf_path) if urdf_path is not None else config_file(DEFAULT_URDF)
    urdf_text = urdf_path.read_text()
    tree = parse_urdf(urdf_text, str(urdf_path))
    jobs = frame_jobs(scenario.seconds, options)
    rng = np.random.default_rng([seed, 99])
    counts = {'ouster': 0, 'zed': 0}
    with bagwrite.open_bag(destination, fmt) as bag:
        _statics(bag, tree, urdf_text)
        for topic in (topics.TRUTH, *topics.TRUTH_EDGES):
            bag.add(topic, 'nav_msgs/msg/Path', bagwrite.qos(True, 10))
        workers = max(1, min(options.workers, os.cpu_count() or 1))
        with ProcessPoolExecutor(workers, initializer=_init_worker,
                                 initargs=(scenario, urdf_text, options)) as pool:
            for done, (job, frame) in enumerate(pool.map(_render, jobs, [seed] * len(jobs), chunksize=2)):
                stamp = EPOCH + job.time
                sensor_stamp = stamp
                if job.sensor == 'ouster' and options.sensor_clock_offset is not None:
                    sensor_stamp = stamp - options.sensor_clock_offset
                mean, spread = LATENCY[job.sensor]
                recorded_ns = int(round((stamp + mean + rng.uniform(-spread, spread)) * 1e9))
                bag.write(TOPICS[job.sensor], recorded_ns,
                          bagwrite.cloud_msg(frame.layout, frame.data, sensor_stamp, FRAMES[job.sensor]))
                bag.write(topics.TRUTH, recorded_ns, bagwrite.path_msg(frame.truth.centre, sensor_stamp, 'base_link'))
                for topic, edge in zip(topics.TRUTH_EDGES, (frame.truth.left, frame.truth.right)):
                    bag.write(topic, recorded_ns, bagwrite.path_msg(edge, sensor_stamp, 'base_link'))
                counts[job.sensor] += 1
                if progress is not None:
                    progress(done + 1, len(jobs))
        counts['gnss'] = write_gnss(bag, scenario, seed)
    return {'path': str(destination), 'scenario': scenario.name, 'seconds': scenario.seconds, 'seed': seed,
            'format': fmt, 'frames': counts}


def write_gnss(bag: bagwrite.BagOutput, scenario: Scenario, seed: int, model: GnssModel = GNSS_MODEL) -> int:
    """The drive's GNSS/INS (sim/gnss.py) as the Novatel driver records it: Odometry of base_link in
    the datum's east-north-up frame, NavSatFix and Imu; and the true pose. Returns the samples."""
    truth = true_track(lambda t: scenario.drive.vehicle_to_world(t, scenario.surface), sample_times(scenario.seconds, model))
    measured = measured_track(truth, model, np.random.default_rng([seed, 77]))
    latitude, longitude, altitude = pymap3d.enu2geodetic(*measured.position.T, DATUM.latitude, DATUM.longitude, DATUM.altitude)
    types = bagwrite.TYPES
    for topic, msgtype in ((topics.GNSS_ODOMETRY, 'nav_msgs/msg/Odometry'), (topics.GNSS_FIX, 'sensor_msgs/msg/NavSatFix'),
                           (topics.GNSS_IMU, 'sensor_msgs/msg/Imu'), (topics.TRUTH_POSE, 'nav_msgs/msg/Odometry')):
        bag.add(topic, msgtype, bagwrite.qos(True, 10))
    for index, t in enumerate(truth.times):
        stamp = EPOCH + float(t)
        recorded_ns = int(round((stamp + GNSS_LATENCY) * 1e9))
        xyz, yaw = measured.position[index].tolist(), float(measured.yaw[index])
        bag.write(topics.GNSS_ODOMETRY, recorded_ns, messages.odometry(
            types, messages.header_at(types, stamp, GNSS_FRAME), 'base_link', xyz, yaw, model.position_sigma,
            model.heading_sigma))
        bag.write(topics.GNSS_FIX, recorded_ns, messages.nav_sat_fix(
            types, messages.header_at(types, stamp, 'gps'), float(latitude[index]), float(longitude[index]),
            float(altitude[index]), model.position_sigma))
        bag.write(topics.GNSS_IMU, recorded_ns, messages.imu_heading(types, messages.header_at(types, stamp, 'imu'), yaw,
                                                                  model.heading_sigma))
        bag.write(topics.TRUTH_POSE, recorded_ns, messages.odometry(
            types, messages.header_at(types, stamp, GNSS_FRAME), 'base_link', truth.position[index].tolist(),
            float(truth.yaw[index]), 0.0, 0.0))
    return int(truth.times.size)


def _statics(bag: bagwrite.BagOutput, tree: UrdfTree, urdf_text: str) -> None:
    """The rig, recorded just before the first cloud; the sensors' connections."""
    bag.add_rig(tree, urdf_text, EPOCH - 0.5)
    for topic in (topics.OUSTER_TOPIC, topics.ZED_TOPIC):
        bag.add(topic, 'sensor_msgs/msg/PointCloud2', bagwrite.SENSOR_QOS[topic])


def write_real_slice(destination: Path, real_dir: Path, seconds: float = 2.0, fmt: str = 'mcap',
                     urdf_name: str = 'vario700_sensorrig_msa.urdf') -> dict:
    """The two real frames as a slice: each published at its sensor's rate for ``seconds``
    (the same scene throughout), with the rig URDF of the recordings. No ground truth."""
    real_dir = Path(real_dir)
    urdf_text = (real_dir / urdf_name).read_text()
    tree = parse_urdf(urdf_text, str(real_dir / urdf_name))
    clouds = {'ouster': read_pcd(real_dir / 'ouster_frame_000.pcd'),
              'zed': read_pcd(real_dir / 'zed2i_frame_000.pcd')}
    options = SliceOptions()
    counts = {'ouster': 0, 'zed': 0}
    with bagwrite.open_bag(destination, fmt) as bag:
        _statics(bag, tree, urdf_text)
        for job in frame_jobs(seconds, options):
            cloud = clouds[job.sensor]
            stamp = EPOCH + job.time
            recorded_ns = int(round((stamp + LATENCY[job.sensor][0]) * 1e9))
            bag.write(TOPICS[job.sensor], recorded_ns, bagwrite.cloud_msg(cloud.layout, cloud.data, stamp, FRAMES[job.sensor]))
            counts[job.sensor] += 1
    return {'path': str(destination), 'scenario': 'real', 'seconds': seconds, 'format': fmt, 'frames': counts}
