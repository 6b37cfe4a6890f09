"""The ground lender (detection/lending.py): a LiDAR cloud's ground rows lent to the stereo clouds after it."""

from __future__ import annotations

from detection_scenes import run

from windrow_centerline.detection.lending import LEND_MAX_AGE, GroundLender
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.synthetic import RidgeScene


def test_ground_lender_lends_recent_lidar_rows_to_stereo_only():
    settings = DetectorSettings()
    lidar = run(RidgeScene(cross_slope=0.02).lattice(0.1, 0.1), settings)
    lender = GroundLender()
    assert lender.tilt_for(settings, 'zed', 10.0) is None  # nothing kept yet
    lender.keep(settings, 'zed', 10.0, lidar)  # a stereo cloud lends nothing
    assert lender.tilt_for(settings, 'zed', 10.0) is None
    lender.keep(settings, 'ouster', 10.0, lidar)
    assert lender.tilt_for(settings, 'zed', 10.0 + LEND_MAX_AGE - 1e-6) is lidar.row_tilt
    assert lender.tilt_for(settings, 'zed', 10.0 - LEND_MAX_AGE + 1e-6) is lidar.row_tilt  # stamps out of order
    assert lender.tilt_for(settings, 'zed', 10.0 + LEND_MAX_AGE + 0.01) is None
    assert lender.tilt_for(settings, 'ouster', 10.0) is None  # LiDARs keep their own ground
    assert lender.tilt_for(DetectorSettings(y_grid_resolution=0.5), 'zed', 10.0) is None  # another grid
