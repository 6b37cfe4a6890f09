"""The core's time on a bag's clouds, outside any node: what the node's callback is measured against.

The core is what make benchmark times: decode (the serialized cloud to a points view) to ridge
points, without the guidance. Each cloud runs once, in recording order, through one pipeline (so a
stereo cloud is lent the latest LiDAR ground, as in the node), either back to back or each at its
recording time (1x). Measured here: on a 2-core VM, a cloud run 24 ms after the last took about
twice as long as one run back to back (the CPU idles in between), which is why both are given.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import time

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.pipeline import CloudPipeline, CloudResult
from windrow_centerline.io.bagread import BagClouds
from windrow_centerline.io.cdr import parse_pointcloud2
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.settings import DetectorSettings, GuidanceSettings


@dataclass(frozen=True)
class CoreTimes:
    """Per sensor, the mean milliseconds of the core per cloud: back to back, and paced at 1x."""

    back_to_back_ms: dict[str, float]
    paced_ms: dict[str, float]


def run_core(pipeline: CloudPipeline, sensor: str, raw: bytes, mount: RigidTransform, stamp: float,
             timings: dict[str, float], with_ridge: bool = True) -> tuple[CloudResult, np.ndarray]:
    """One serialized cloud decoded as the node decodes it (a points view, its alpha where the
    sensor filters) and through the pipeline: (the result, the points). ``timings`` gets 'decode',
    the detector's stages and 'guidance'."""
    started = time.perf_counter()
    cloud = parse_pointcloud2(raw)
    points = xyz_view(cloud.layout, cloud.data)
    filtered = pipeline.detector_settings.for_sensor(sensor).cloud_filter is not None
    alpha = alpha_view(cloud.layout, cloud.data) if filtered else None
    timings['decode'] = (time.perf_counter() - started) * 1e3
    return pipeline.process(sensor, points, mount, stamp, time.monotonic(), timings=timings, with_ridge=with_ridge,
                            alpha=alpha), points


def _core_ms(bag: Path, urdf: Path | None, settings: DetectorSettings, sensors: list[str],
             paced: bool) -> dict[str, float]:
    pipeline = CloudPipeline(sensors, settings, GuidanceSettings())
    times: dict[str, list[float]] = {}
    first: tuple[int, float] | None = None  # (recorded ns, monotonic s) of the first cloud
    for cloud in BagClouds(bag, urdf):
        if cloud.sensor not in sensors:
            continue
        if paced:
            first = first or (cloud.recorded_ns, time.monotonic())
            time.sleep(max(0.0, first[1] + (cloud.recorded_ns - first[0]) * 1e-9 - time.monotonic()))
        timings: dict[str, float] = {}
        started = time.perf_counter()
        run_core(pipeline, cloud.sensor, cloud.raw, cloud.mount, cloud.stamp, timings, with_ridge=False)
        times.setdefault(cloud.sensor, []).append((time.perf_counter() - started) * 1e3 - timings['guidance'])
    return {sensor: float(np.mean(values)) for sensor, values in times.items()}


def core_times(bag: Path, urdf: Path | None, settings: DetectorSettings, sensors: list[str]) -> CoreTimes:
    """The core on every cloud of ``bag`` of ``sensors`` (the rig: ``urdf``, else the bag's or the
    packaged one), back to back, then paced at the clouds' recording times."""
    return CoreTimes(_core_ms(bag, urdf, settings, sensors, paced=False), _core_ms(bag, urdf, settings, sensors, paced=True))
