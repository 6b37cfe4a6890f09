"""Single simulated frames, for benchmarks and tests that need one realistic cloud."""

from __future__ import annotations

import numpy as np

from windrow_centerline.io.cloud import CloudLayout
from windrow_centerline.io.urdf import UrdfTree
from windrow_centerline.sim.field import HeightRaster
from windrow_centerline.sim.render import Renderer
from windrow_centerline.sim.scenarios import Scenario
from windrow_centerline.sim.sensors import OusterModel, ZedModel


def zed_model_for(points: int, raw: bool = False) -> ZedModel:
    """A ZED model whose filtered cloud (``raw``: raw cloud) has about ``points`` points (66k, raw
    91k at the defaults, looking at a windrow)."""
    scale = np.sqrt(points / (91_000 if raw else 66_000))
    base = ZedModel()
    return ZedModel(columns=int(base.columns * scale), rows=int(base.rows * scale), raw=raw)


def sensor_cloud(scenario: Scenario, sensor: str, time: float = 0.0, seed: int = 0,
                 model: OusterModel | ZedModel | None = None, tree: UrdfTree | None = None) -> tuple[CloudLayout, bytes]:
    """One cloud of ``sensor`` ('ouster' or 'zed') at ``time`` into the drive."""
    x, y = scenario.drive.vehicle_to_world(time, scenario.surface).translation[:2]
    # the field's heights around this one pose only: a whole drive's raster costs more than the frame
    raster = HeightRaster.build(scenario.surface, (x - 25.0, x + 25.0), (y - 10.0, y + 45.0))
    model = model or (OusterModel() if sensor == 'ouster' else ZedModel())
    frame = Renderer(scenario, {sensor: model}, tree, raster).render(sensor, time, np.random.default_rng(seed))
    return frame.layout, frame.data
