"""Single simulated frames, for benchmarks and tests that need one realistic cloud."""

from __future__ import annotations

import numpy as np

from windrow_centerline.cloud import CloudLayout
from windrow_centerline.params import DEFAULT_SENSOR_FRAMES as SENSOR_FRAMES
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.sim.field import HeightRaster
from windrow_centerline.sim.scenarios import Scenario
from windrow_centerline.sim.sensors import OusterModel, ZedModel
from windrow_centerline.urdf import UrdfTree, load_urdf



def zed_model_for(points: int) -> ZedModel:
    """A ZED model whose filtered cloud has about ``points`` points (66k at the defaults)."""
    scale = np.sqrt(points / 66_000)
    base = ZedModel()
    return ZedModel(columns=int(base.columns * scale), rows=int(base.rows * scale))


def sensor_frame(scenario: Scenario, sensor: str, time: float = 0.0, seed: int = 0,
                 model: OusterModel | ZedModel | None = None, tree: UrdfTree | None = None) -> tuple[CloudLayout, bytes]:
    """One cloud of ``sensor`` ('ouster' or 'zed') at ``time`` into the drive."""
    tree = tree or load_urdf(config_file(DEFAULT_URDF))
    model = model or (OusterModel() if sensor == 'ouster' else ZedModel())
    vehicle = scenario.drive.vehicle_to_world(time, scenario.surface)
    x, y = vehicle.translation[:2]
    raster = HeightRaster.build(scenario.surface, (x - 25.0, x + 25.0), (y - 10.0, y + 45.0))
    pose = vehicle @ tree.transform('base_link', SENSOR_FRAMES[sensor])
    return model.capture(scenario.surface, raster, pose, np.random.default_rng(seed))
