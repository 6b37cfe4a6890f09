"""The grid stage (detection/grid.py): the points near the grid in the target frame, and the cells they fall in."""

from __future__ import annotations

from detection_scenes import DEFAULT, run
import numpy as np

from windrow_centerline.detection.detector import detect
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import xyz_view
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.synthetic import RidgeScene, into_sensor, ouster_cloud


def test_rows_with_too_few_points_give_no_centerline_point():
    # Points only up to 7 m ahead, and the far rows thinned below min_points_per_cell.
    points = RidgeScene(offset=0.2, forward_span=(2.0, 7.0)).lattice(0.05, 0.05)
    line = run(points).centerline
    np.testing.assert_allclose(line.forward, [4.5, 5.5, 6.5])
    sparse = RidgeScene(offset=0.2).lattice(0.4, 0.5)  # 2 points per cell
    assert len(run(sparse).centerline) == 0
    assert len(run(sparse, DetectorSettings.paper(min_points_per_cell=2)).centerline) == 6


def test_no_points_at_all():
    detection = run(np.empty((0, 3)))
    assert len(detection.centerline) == 0 and detection.points_in_grid == 0


def test_extrinsics_are_applied():
    # The same scene seen from a sensor 3 m up and pitched down gives the same line.
    points = RidgeScene(offset=0.2).lattice(0.05, 0.05)
    sensor = RigidTransform.from_xyz_rpy((0.1, 0.26, 2.98), (0.0, -0.812851, -1.570796))
    layout, data = ouster_cloud(into_sensor(points, sensor), rows=128, columns=512)
    line = detect(xyz_view(layout, data), sensor, DEFAULT).centerline
    np.testing.assert_allclose(line.lateral, 0.2, atol=1e-4)
