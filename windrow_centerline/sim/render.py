"""The one render step of a simulated drive (the tractor's pose at a time, each sensor's cloud from
its URDF mount, the truth seen from the tractor) and the one frame schedule of the sensors."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Union

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import CloudLayout
from windrow_centerline.io.urdf import UrdfTree, load_urdf
from windrow_centerline.params import DEFAULT_SENSOR_FRAMES
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.sim.field import HeightRaster
from windrow_centerline.sim.scenarios import Scenario
from windrow_centerline.sim.sensors import OusterModel, ZedModel
from windrow_centerline.sim.truth import Truth, truth_in_vehicle

SensorModel = Union[OusterModel, ZedModel]
# The ZED's first frame comes this long [s] after the Ouster's, so their frames interleave.
SENSOR_PHASE = {'ouster': 0.0, 'zed': 0.013}


@dataclass(frozen=True, kw_only=True)
class RenderedFrame:
    sensor: str
    time: float  # [s] since the drive started
    layout: CloudLayout
    data: bytes  # the cloud as the sensor's driver lays it out, in the sensor's frame
    mount: RigidTransform  # base_link <- sensor
    vehicle: RigidTransform  # world <- base_link at ``time``
    truth: Truth  # the followed windrow in base_link


class Renderer:
    """A scenario's sensors rendered from their mounts on the rig (``tree``, else the packaged
    URDF). ``raster``: the field's heights to cast rays on (default: the whole drive's)."""

    def __init__(self, scenario: Scenario, models: Mapping[str, SensorModel], tree: UrdfTree | None = None,
                 raster: HeightRaster | None = None) -> None:
        tree = tree or load_urdf(config_file(DEFAULT_URDF))
        self.scenario = scenario
        self.models = dict(models)
        self.mounts = {sensor: tree.transform('base_link', DEFAULT_SENSOR_FRAMES[sensor]) for sensor in self.models}
        self._raster = raster

    @property
    def raster(self) -> HeightRaster:
        if self._raster is None:  # made on first use: a renderer asked only for poses needs none
            self._raster = self.scenario.raster()
        return self._raster

    def pose(self, time: float) -> tuple[RigidTransform, Truth]:
        """The tractor at ``time`` into the drive (world <- base_link) and the truth seen from it."""
        scenario = self.scenario
        vehicle = scenario.drive.vehicle_to_world(time, scenario.surface)
        return vehicle, truth_in_vehicle(scenario.followed, scenario.surface, vehicle)

    def render(self, sensor: str, time: float, rng: np.random.Generator) -> RenderedFrame:
        """``sensor``'s cloud at ``time`` into the drive (its noise drawn from ``rng``)."""
        vehicle, truth = self.pose(time)
        mount = self.mounts[sensor]
        layout, data = self.models[sensor].capture(self.scenario.surface, self.raster, vehicle @ mount, rng)
        return RenderedFrame(sensor=sensor, time=time, layout=layout, data=data, mount=mount, vehicle=vehicle, truth=truth)


@dataclass(frozen=True)
class ScheduledFrame:
    sensor: str
    index: int  # the sensor's frame number
    time: float  # [s] since the drive started


def frame_schedule(seconds: float, rates: Mapping[str, float],
                   off: Mapping[str, float] | None = None) -> list[ScheduledFrame]:
    """Every frame of the sensors (rates in Hz) within ``seconds``, in time order; ``off``:
    sensor -> the time it stops sending."""
    off = off or {}
    frames = []
    for sensor, rate in rates.items():
        phase = SENSOR_PHASE.get(sensor, 0.0)
        until = min(seconds, off.get(sensor, seconds))
        count = int(np.floor((seconds - phase) * rate)) + 1
        frames += [ScheduledFrame(sensor, k, phase + k / rate) for k in range(count) if phase + k / rate < until]
    return sorted(frames, key=lambda frame: frame.time)
