"""The ground stage (detection/ground.py): each row's ground line, the grid's slope, a LiDAR's ground lent to a stereo cloud."""

from __future__ import annotations

from dataclasses import replace

from detection_scenes import DEFAULT, IDENTITY, POINTS, counting, run
import numpy as np

from windrow_centerline.detection import ground as ground_module
from windrow_centerline.detection.detector import detect
from windrow_centerline.detection.grid import build_grid, region_points
from windrow_centerline.detection.ground import ground_lines
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.synthetic import RidgeScene


def test_row_ground_line_removes_the_cross_slope_bias():
    # On 6 % cross slope the uphill cells outweigh the downhill ones: the paper's centroid moves
    # uphill. Subtracting a line fitted to each row's lower cells restores the symmetric case.
    scene = RidgeScene(offset=0.2, cross_slope=0.06)
    points = scene.lattice(0.05, 0.05)
    paper = run(points).centerline
    assert np.min(paper.lateral_raw - 0.2) > 0.03
    grounded = run(points, DetectorSettings.paper(ground_model='row_line')).centerline
    np.testing.assert_allclose(grounded.lateral_raw, 0.2, atol=1e-4)
    # the reported height stays that of the surface (not of the relief)
    np.testing.assert_allclose(grounded.height, paper.height, atol=0.05)


def test_rows_tilted_by_rough_ground_and_a_lent_ground():
    # The ground tilted by a different amount under each row (+-3 %, as rough ground has it
    # under a windrow), a ridge on it. A parabolic section on ground of slope s leans by
    # s (W/2)^2 / 2H = 0.8 s: 2.4 cm at 3 %. row_line sees each row's tilt; one cross slope for
    # the grid cannot; lent the first cloud's row tilts (lidar_rows), it reads as row_line does.
    # (The references alone: the ground beside the edges, edge_ground_tilt, would see it too.)
    tilts = np.array([0.03, -0.02, 0.01, -0.03, 0.02, 0.0])
    scene = RidgeScene(offset=0.3, width=1.6)
    points = scene.lattice(0.05, 0.05)
    row = np.floor(points[:, 1] - 4.0).astype(np.int64)
    tilted = (row >= 0) & (row < 6)
    points[tilted, 2] += tilts[row[tilted]] * points[tilted, 0]
    own = run(points, DetectorSettings(edge_ground_tilt=False))
    np.testing.assert_allclose(np.diff(own.row_tilt[:6]), np.diff(tilts), atol=1e-6)  # less the mean
    assert np.max(np.abs(own.centerline.lateral_raw - 0.3)) < 0.003
    shared = run(points, DetectorSettings(ground_model='grid_slope', edge_ground_tilt=False)).centerline
    assert np.max(np.abs(shared.lateral_raw - 0.3)) > 0.015
    lent = detect(points.astype(np.float32), IDENTITY, DetectorSettings(ground_model='lidar_rows', edge_ground_tilt=False),
                  lent_tilt=own.row_tilt).centerline
    assert np.max(np.abs(lent.lateral_raw - 0.3)) < 0.003
    # without a lender lidar_rows is grid_slope
    alone = run(points, DetectorSettings(ground_model='lidar_rows', edge_ground_tilt=False)).centerline
    np.testing.assert_array_equal(alone.lateral_raw, shared.lateral_raw)
    # and the ground beside the edges gives grid_slope each row's tilt back
    edges = run(points, DetectorSettings(ground_model='grid_slope')).centerline
    assert np.max(np.abs(edges.lateral_raw - 0.3)) < 0.003


def test_ground_tilted_under_the_windrow_is_read_beside_its_edges():
    # Rough ground tilts under a windrow by more than the row's ground line, fitted to the lower
    # cells across the grid, takes in: here 5 % over the windrow and 0.5 m beyond its edges,
    # sloping back further out. A parabolic section leans by (W/2)^2 / 2H = 0.8 m per unit of the
    # tilt the line misses. The ground just outside the edges lies on the 5 %: tilted by it, the
    # centre is found exactly.
    centre = -0.4
    scene = RidgeScene(offset=centre, width=1.6)
    points = scene.lattice(0.05, 0.05)
    across = points[:, 0] - centre
    reach = scene.width / 2 + 0.5
    points[:, 2] += 0.05 * np.where(np.abs(across) < reach, across,
                                    np.sign(across) * np.maximum(2 * reach - np.abs(across), 0.0))
    settings = DetectorSettings()
    grid = build_grid(region_points(points.astype(np.float32), IDENTITY, settings), settings)
    line = ground_lines(grid, settings)
    missed = 0.05 - (line[:6, 1] - line[:6, 0]) / settings.x_grid_resolution
    lean = missed * (scene.width / 2) ** 2 / (2 * scene.height)
    assert np.min(lean) > 0.01
    plain = run(points, DetectorSettings(edge_ground_tilt=False)).centerline
    np.testing.assert_allclose(plain.lateral_raw - centre, lean, rtol=0.25)
    edges = run(points, settings).centerline
    assert np.max(np.abs(edges.lateral_raw - centre)) < 0.001


def test_ridge_without_ground_beside_both_edges_keeps_its_line():
    # The windrow's right edge at x = 1.8 m, 0.2 m inside the grid (x_max 2 m): too little ground
    # shows beside it (a strip that may hold the last of the hay, then two of ground), so nothing
    # tilts it and the centre is the one the row's line alone gives.
    scene = RidgeScene(offset=1.0, width=1.6, cross_slope=0.02)
    points = scene.lattice(0.05, 0.05)
    points[:, 2] += 0.03 * np.clip(points[:, 0] - 0.5, 0.0, None)  # and a bend the line cannot follow
    plain = run(points, DetectorSettings(edge_ground_tilt=False)).centerline
    edges = run(points, DetectorSettings()).centerline
    assert len(edges) == 6
    np.testing.assert_array_equal(edges.lateral_raw, plain.lateral_raw)


def test_wide_grid_takes_each_rows_ground_beside_the_windrow():
    # Flat ground under a windrow at x = 0.3 m, and the field falling away 8 % into a ditch from
    # 2.5 m right of the vehicle. The default 4 m grid does not reach the ditch: the centre is
    # exact. On a 12 m grid one pass puts the ditch among each row's lowest cells, its ground
    # line tilts down to the right and the line lands 0.36 m off; the second pass, over the points
    # within line_window / 2 of that line, sees what the 4 m grid sees and gives its centre.
    points = RidgeScene(offset=0.3, width=1.6, lateral_span=(-7.0, 7.0)).lattice(0.05, 0.05)
    points[:, 2] -= 0.08 * np.clip(points[:, 0] - 2.5, 0.0, None)
    narrow = run(points, DetectorSettings()).centerline
    np.testing.assert_allclose(narrow.lateral, 0.3, atol=1e-3)
    one_pass = run(points, DetectorSettings(x_min=-6.0, x_max=6.0, line_window=0.0)).centerline
    assert len(one_pass) == 6 and np.min(np.abs(one_pass.lateral - 0.3)) > 0.2
    wide = run(points, DetectorSettings(x_min=-6.0, x_max=6.0)).centerline
    np.testing.assert_array_equal(wide.rows, narrow.rows)
    np.testing.assert_allclose(wide.lateral, narrow.lateral, atol=1e-3)
    np.testing.assert_allclose(wide.forward, narrow.forward, atol=1e-3)


def test_ground_seen_on_one_side_takes_the_rows_slope():
    # The far row of a 1 % cross slope with its windrow hidden (no points within 0.9 m of the
    # centre, nor beyond 1.6 m right) and its left ground dipping 6 % over the metre that shows:
    # a line of its own through those cells runs down to the right (5 % net) and leaves the
    # right-hand ground 0.19-0.21 m above it, a ridge over min_ridge_height at x = 1.2 m. Seen on
    # one side only, the row takes the other rows' slope instead: no ridge, no point. (The ZED on
    # the irregular windrow, seed 15: that row came out 1.40 m off.)
    scene = RidgeScene(offset=0.0, width=1.6, cross_slope=0.01)
    points = scene.lattice(0.05, 0.05)
    far = (points[:, 1] >= 9.0) & (points[:, 1] < 10.0)
    points = points[~(far & ((np.abs(points[:, 0]) < 0.9) | (points[:, 0] > 1.6)))]
    far = (points[:, 1] >= 9.0) & (points[:, 1] < 10.0)
    left = far & (points[:, 0] < 0.0)
    points[left, 2] -= 0.06 * (points[left, 0] + 2.0)  # 0 at the grid's edge, -6.6 cm at x = -0.9
    points[far & (points[:, 0] > 0.0), 2] += 0.02
    detection = run(points, DetectorSettings())
    line = detection.centerline
    np.testing.assert_array_equal(line.rows, np.arange(5))
    assert np.max(np.abs(line.lateral_raw)) < 0.01
    # with ground both sides a row keeps its own slope (the rough-ground test above), and so do
    # the near rows here: their lines follow the 1 % slope
    np.testing.assert_allclose(detection.row_tilt[:5], 0.0, atol=1e-9)


def test_the_ground_line_is_only_made_where_the_settings_use_it():
    points = RidgeScene(offset=0.2, ground_noise=0.01).scatter(20_000, np.random.default_rng(5)).astype(np.float32)
    paper = detect(points, IDENTITY, DetectorSettings.paper())
    assert len(paper.centerline) and paper.centerline.crest is None and paper.row_tilt is None
    improved = detect(points, IDENTITY, DetectorSettings())
    assert improved.centerline.crest is not None and np.all(improved.centerline.crest > 0.2)
    assert improved.row_tilt is not None and improved.row_tilt.shape == (DEFAULT.forward_cells,)
    # a LiDAR cloud whose tilts no stereo sensor takes lends none
    assert detect(points, IDENTITY, replace(DetectorSettings(), stereo_ground_model='grid_slope')).row_tilt is None


def test_ground_refits_stop_once_their_cells_repeat(monkeypatch):
    # The same lowest cells give the same lines again, so the refits stop there: the ground is
    # that of every refit run.
    scene = RidgeScene(offset=0.2, cross_slope=0.04)
    grid = build_grid(region_points(scene.lattice(0.05, 0.05).astype(np.float32), IDENTITY, POINTS), POINTS)
    usable, cells = grid.counts >= POINTS.min_points_per_cell, POINTS.lateral_centres
    lines = counting(monkeypatch, ground_module, '_row_lines')
    stopped = ground_module.row_ground(grid.heights, usable, cells, refits=4)
    n_stopped = len(lines)
    monkeypatch.setattr(np, 'array_equal', lambda *args, **kwargs: False)
    every = ground_module.row_ground(grid.heights, usable, cells, refits=4)
    np.testing.assert_array_equal(stopped, every)
    assert len(lines) - n_stopped == 5 and n_stopped < 5
