"""The detector against geometry (answers known from the scene) and against a literal port
of the reference C++ node (test/reference_port.py)."""

from __future__ import annotations

from dataclasses import asdict, replace
import math

import numpy as np
import pytest
from reference_port import reference_centerline

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection import fit as fit_module, ground as ground_module
from windrow_centerline.detection.detector import detect, shadowed_rows, with_neighbours
from windrow_centerline.detection.fit import MAX_RELATIVE_NOISE, fit_line, moving_average, robust_polyfit
from windrow_centerline.detection.grid import build_grid, region_points
from windrow_centerline.detection.ground import ground_lines
from windrow_centerline.detection.lending import LEND_MAX_AGE, GroundLender
from windrow_centerline.detection.noise import row_sigmas
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import xyz_view
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.synthetic import RidgeScene, into_sensor, ouster_cloud, to_vehicle_axes

IDENTITY = RigidTransform.identity()
DEFAULT = DetectorSettings.paper()
ROW_CENTRES = np.arange(4.5, 10.0, 1.0)  # rows 4-5 ... 9-10 m; the 7th (10-11) only gets y == 10


def run(points: np.ndarray, settings: DetectorSettings = DEFAULT, transform: RigidTransform = IDENTITY):
    return detect(points.astype(np.float32), transform, settings)


@pytest.mark.parametrize('centre', [0.0, 0.2, -0.6, 1.0])
def test_symmetric_ridge_on_a_cell_centre_or_boundary_is_found_exactly(centre):
    # A lattice symmetric about every cell boundary, and a ridge centred on a cell centre or
    # boundary: the weighted centroid is the centre up to float32 rounding.
    points = RidgeScene(offset=centre).lattice(0.05, 0.05)
    line = run(points).centerline
    np.testing.assert_allclose(line.forward, ROW_CENTRES)
    np.testing.assert_allclose(line.lateral_raw, centre, atol=1e-5)
    np.testing.assert_allclose(line.lateral, centre, atol=1e-5)
    # Path height: the weight-averaged height of the cells above the threshold, inside the ridge.
    assert np.all((line.height > 0.1) & (line.height < 0.4))


def test_offset_ridge_between_cells_is_within_the_quantization_bound():
    # Cells are 0.4 m wide: a ridge centred at an arbitrary offset is pulled towards cell centres,
    # by less than a quarter cell for a ridge of two or more cells.
    for centre in np.linspace(-1.0, 1.0, 11):
        line = run(RidgeScene(offset=centre, width=1.6).lattice(0.05, 0.05)).centerline
        assert len(line) == 6
        assert np.max(np.abs(line.lateral_raw - centre)) < 0.1


def test_yawed_ridge_end_rows_carry_the_moving_average_bias():
    # A straight ridge at 5 degrees: row centroids follow it; the shrinking-window average keeps
    # the interior rows on the line but pulls the first/last rows by one row of slope
    # (window 5, first row averages rows 0-2 = the value at row 1): 1.0 m * tan(5 deg) = 8.7 cm.
    heading = math.radians(5.0)
    scene = RidgeScene(offset=-0.5, heading=heading, width=1.6)
    line = run(scene.lattice(0.05, 0.05)).centerline
    truth = scene.centre(line.forward)
    slope = math.tan(heading)
    assert np.max(np.abs(line.lateral_raw - truth)) < 0.1  # cell quantization only
    bias = moving_average(truth, 5) - truth
    np.testing.assert_allclose(bias[[0, -1]], [slope * 1.0, -slope * 1.0], atol=1e-9)
    np.testing.assert_allclose(bias[[1, -2]], [slope * 0.5, -slope * 0.5], atol=1e-9)
    np.testing.assert_allclose(bias[2:-2], 0.0, atol=1e-9)
    end_error = line.lateral[[0, -1]] - truth[[0, -1]]
    np.testing.assert_allclose(end_error, [slope, -slope], atol=0.05)


def test_rows_with_too_few_points_give_no_centerline_point():
    # Points only up to 7 m ahead, and the far rows thinned below min_points_per_cell.
    points = RidgeScene(offset=0.2, forward_span=(2.0, 7.0)).lattice(0.05, 0.05)
    line = run(points).centerline
    np.testing.assert_allclose(line.forward, [4.5, 5.5, 6.5])
    sparse = RidgeScene(offset=0.2).lattice(0.4, 0.5)  # 2 points per cell
    assert len(run(sparse).centerline) == 0
    assert len(run(sparse, DetectorSettings.paper(min_points_per_cell=2)).centerline) == 6


def test_flat_field_gives_no_centerline():
    points = RidgeScene(height=0.0).lattice(0.05, 0.05)
    detection = run(points)
    assert len(detection.centerline) == 0
    assert detection.ridge_points.shape == (0, 3)
    assert detection.points_in_grid > 0


def test_no_points_at_all():
    detection = run(np.empty((0, 3)))
    assert len(detection.centerline) == 0 and detection.points_in_grid == 0


def test_forward_axis_x_is_the_same_detector_turned():
    points = RidgeScene(offset=0.4, heading=0.05).lattice(0.05, 0.05)
    along_y = run(points).centerline
    rep103 = DetectorSettings.paper(forward_axis='x', x_min=4.0, x_max=10.0, y_min=-2.0, y_max=2.0,
                              x_grid_resolution=1.0, y_grid_resolution=0.4)
    along_x = run(to_vehicle_axes(points, 'x'), rep103).centerline
    np.testing.assert_allclose(along_x.lateral, along_y.lateral, atol=1e-6)
    np.testing.assert_allclose(along_x.xyz()[:, [1, 0, 2]], along_y.xyz(), atol=1e-6)


def test_extrinsics_are_applied():
    # The same scene seen from a sensor 3 m up and pitched down gives the same line.
    points = RidgeScene(offset=0.2).lattice(0.05, 0.05)
    sensor = RigidTransform.from_xyz_rpy((0.1, 0.26, 2.98), (0.0, -0.812851, -1.570796))
    layout, data = ouster_cloud(into_sensor(points, sensor), rows=128, columns=512)
    line = detect(xyz_view(layout, data), sensor, DEFAULT).centerline
    np.testing.assert_allclose(line.lateral, 0.2, atol=1e-4)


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


POINTS = DetectorSettings()  # the defaults: row_centroid points
CELLS = DetectorSettings(row_centroid='cells')


def test_points_centroid_has_no_cell_quantization():
    # The cell centroid is pulled towards cell centres (up to 0.9 cm here, for a 1.6 m ridge on
    # 0.4 m cells); the points' symmetric window is not: only the 5 cm lattice's own asymmetry
    # about an arbitrary centre is left (measured 0.04 mm).
    quantization = []
    for centre in np.linspace(-0.93, 0.87, 13):
        points = RidgeScene(offset=centre, width=1.6).lattice(0.05, 0.05)
        line = run(points, POINTS).centerline
        assert len(line) == 6
        assert np.max(np.abs(line.lateral_raw - centre)) < 0.001
        quantization.append(np.max(np.abs(run(points, CELLS).centerline.lateral_raw - centre)))
    assert max(quantization) > 0.005


@pytest.mark.parametrize('centre', [0.13, -0.37, 0.51])
def test_points_centroid_is_not_pulled_by_denser_sampling(centre):
    # The left half of the ridge sampled four times as densely: a mean over the points would sit
    # 3/8 of the half-width over on that side ((4 * -0.3 + 0.3) / 5 = -18 cm); each half-cell
    # strip counts once, so only the strip the change falls in is weighted wrongly (measured <= 0.5 cm).
    scene = RidgeScene(offset=centre, width=1.6)
    dense, sparse = scene.lattice(0.0125, 0.05), scene.lattice(0.05, 0.05)
    points = np.vstack([dense[dense[:, 0] < centre], sparse[sparse[:, 0] >= centre]])
    line = run(points, POINTS).centerline
    assert len(line) == 6 and np.max(np.abs(line.lateral_raw - centre)) < 0.01


@pytest.mark.parametrize('centre', [0.13, 0.51])
def test_flank_in_shadow_is_bridged_and_interpolated(centre):
    # No points 0.1-0.7 m left of the centre (the flank hidden behind a nearer part of a curving
    # windrow, as the simulator's ZED sees it): the cells either side are one ridge, and the hole
    # is filled by a straight line across it; that lies under the true (convex) flank, so the
    # centre still leans a few cm to the seen side (measured 3.9-4.8 cm). The paper's cells lean
    # 25 cm.
    points = RidgeScene(offset=centre, width=1.6).lattice(0.05, 0.05)
    points = points[~((points[:, 0] > centre - 0.7) & (points[:, 0] < centre - 0.1))]
    line = run(points, POINTS).centerline
    assert len(line) == 6 and np.all(line.ridge_count == 1)
    assert np.max(np.abs(line.lateral_raw - centre)) < 0.06
    assert np.max(np.abs(run(points, CELLS).centerline.lateral_raw - centre)) > 0.15


@pytest.mark.parametrize('near_share', [0.3, 0.5])
def test_points_centroid_is_read_where_the_row_was_seen(near_share):
    # A ridge at 10 degrees (17.6 cm of lateral per metre) whose rows are sampled only over their
    # near part (as sparse rings or range leave a row): a row's centroid is the centre where its
    # points lie, so the point is put there, and each point is a sample of the windrow. At the
    # row's middle (the cells, as the paper) the same centroid is 17.6 cm x (0.5 - share / 2)
    # off (6.2 cm for 0.3). (The straight fit is right either way on a straight ridge; on a
    # meandering one the residual it keeps is only right where it was measured.)
    scene = RidgeScene(offset=-0.4, heading=math.radians(10.0), width=1.6)
    points = scene.lattice(0.05, 0.05)
    points = points[(points[:, 1] % 1.0) < near_share]
    line = run(points, POINTS).centerline
    assert len(line) == 6
    np.testing.assert_allclose(line.forward, ROW_CENTRES - 0.5 + near_share / 2, atol=0.03)
    assert np.max(np.abs(line.lateral_raw - scene.centre(line.forward))) < 0.01
    assert np.max(np.abs(line.lateral - scene.centre(line.forward))) < 0.01
    cells = run(points, CELLS).centerline
    np.testing.assert_allclose(cells.forward, ROW_CENTRES)
    off = 0.176 * (0.5 - near_share / 2)
    np.testing.assert_allclose(np.abs(cells.lateral_raw - scene.centre(cells.forward)), off, atol=0.02)


@pytest.mark.parametrize('y_grid_resolution', [1.0, 0.4])
def test_ridge_points_are_all_points_near_a_centerline_point(y_grid_resolution):
    # Centerline points lie where their rows' points lie: at the front of a row, the radius (0.7
    # rows) reaches past the middle of the row before. Against a plain search over all points.
    settings = DetectorSettings(y_grid_resolution=y_grid_resolution)
    scene = RidgeScene(offset=-0.3, heading=math.radians(6.0), width=1.6)
    points = scene.lattice(0.05, 0.05)
    row, within = np.divmod(points[:, 1], y_grid_resolution)
    points = points[(row % 2 == 0) | (within < 0.15 * y_grid_resolution)].astype(np.float32)  # odd rows: their front
    detection = run(points, settings)
    line = detection.centerline
    assert len(line) == round(6 / y_grid_resolution) and np.any(np.abs(line.forward - settings.row_centres[line.rows]) > 0.1)
    cell_lateral = np.trunc((line.lateral - settings.lateral_min) / settings.lateral_resolution)
    expected = []
    for k in range(len(line)):
        in_cell = ((np.floor((points[:, 0] - settings.lateral_min) / settings.lateral_resolution) == cell_lateral[k])
                   & (np.floor((points[:, 1] - settings.forward_min) / settings.forward_resolution) == line.rows[k]))
        heights = np.sort(points[in_cell, 2])[::-1]
        floor = heights[min(max(1, int(heights.size * settings.ridge_keep_percent / 100.0)), heights.size) - 1]
        near = np.hypot(points[:, 0] - line.lateral[k], points[:, 1] - line.forward[k]) <= settings.ridge_radius
        expected.append(points[near & (points[:, 2] >= floor)])
    np.testing.assert_array_equal(detection.ridge_points, np.vstack(expected))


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


def test_second_pass_keeps_the_neighbours_the_first_saw_per_row():
    # The second pass sees no neighbour (its points stop 2 m from the line): each of its rows
    # takes the ridges and neighbour the first pass found in that row; a row the first pass did
    # not have keeps its own.
    def line(rows, ridges, neighbour):
        zero = np.zeros(len(rows))
        return Centerline(np.array(rows), zero + 5.0, zero, zero, zero, 'y', zero, zero, zero, np.array(ridges),
                          np.array(neighbour, dtype=np.float64), np.zeros(len(rows), dtype=bool))

    first = line([0, 2, 3], [2, 2, 1], [-3.4, -3.5, np.nan])
    kept = with_neighbours(line([0, 1, 3, 4], [1, 1, 1, 1], [np.nan] * 4), first)
    np.testing.assert_array_equal(kept.ridge_count, [2, 1, 1, 1])
    np.testing.assert_array_equal(kept.neighbour, [-3.4, np.nan, np.nan, np.nan])
    np.testing.assert_array_equal(kept.rows, [0, 1, 3, 4])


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


@pytest.mark.parametrize('fit', ['line', 'quadratic'])
def test_robust_fit_has_no_end_row_bias_on_a_heading(fit):
    heading = math.radians(5.0)
    scene = RidgeScene(offset=-0.5, heading=heading, width=1.6)
    settings = DetectorSettings.paper(centerline_fit=fit)
    line = run(scene.lattice(0.05, 0.05), settings).centerline
    # the paper's moving average is off by tan(5 deg) = 8.7 cm at the end rows (test above)
    assert np.max(np.abs(line.lateral - scene.centre(line.forward))) < 0.01


def test_curve_is_followed_by_the_quadratic():
    scene = RidgeScene(offset=0.1, curvature=0.02, width=1.6)
    truth = scene.centre
    paper = run(scene.lattice(0.05, 0.05)).centerline
    fitted = run(scene.lattice(0.05, 0.05), DetectorSettings.paper(centerline_fit='quadratic')).centerline
    assert np.max(np.abs(fitted.lateral - truth(fitted.forward))) < 0.015
    assert np.max(np.abs(paper.lateral - truth(paper.forward))) > 0.05


def test_robust_fit_is_not_bent_by_one_bad_row():
    scene = RidgeScene(offset=0.0, width=1.6)
    points = scene.lattice(0.05, 0.05)
    # a bale-sized heap 1.2 m to the right in the 6-7 m row drags that row's centroid over
    heap = RidgeScene(offset=1.4, width=0.8, height=0.9, ridge_start=6.1, ridge_end=6.9).lattice(0.05, 0.05)
    points = np.vstack([points, heap[heap[:, 2] > 0]])
    settings = DetectorSettings.paper(centerline_fit='line', fit_residual_sigma=0.0)
    line = run(points, settings).centerline
    bad = line.forward == 6.5
    assert abs(line.lateral_raw[bad][0]) > 0.08
    np.testing.assert_allclose(line.lateral, 0.0, atol=0.02)


def test_fit_weighs_each_row_by_its_noise_and_gives_its_sigma():
    # Rows 4.5-9.5 m on a straight windrow, the 9.5 m one 6 cm off. A LiDAR's rows all have
    # row_sigma; a stereo camera's 9.5 m row has sqrt(9.5 / 5) = 1.38 times it: 1 / 1.9 of the
    # weight, so it bends the line less. A row's noise counts at most MAX_RELATIVE_NOISE (2) times.
    forward = np.arange(4.5, 10.0, 1.0)
    raw = np.where(forward > 9.0, 0.06, 0.0)
    line = Centerline(np.arange(6), forward, raw, np.full(6, 0.4), raw, 'y', forward, np.full(6, 200.0),
                      np.full(6, 0.4))
    settings = DetectorSettings(centerline_fit='line', fit_residual_sigma=0.0)
    lidar, stereo = fit_line(line, settings), fit_line(line, replace(settings, stereo=True))
    np.testing.assert_allclose(lidar.sigma, settings.row_sigma)
    np.testing.assert_allclose(stereo.sigma, row_sigmas(line, settings.row_sigma, stereo=True))
    assert stereo.sigma[-1] == pytest.approx(settings.row_sigma * math.sqrt(9.5 / 5.0))
    assert abs(stereo.lateral[0]) < 0.8 * abs(lidar.lateral[0]) and abs(stereo.lateral[0]) > 0
    # the weights the fit takes, by hand: 1 / (range / 5 m) past 5 m
    weights = 1.0 / np.minimum(stereo.sigma / settings.row_sigma, MAX_RELATIVE_NOISE) ** 2
    np.testing.assert_allclose(weights, [1, 1 / 1.1, 1 / 1.3, 1 / 1.5, 1 / 1.7, 1 / 1.9], rtol=1e-9)
    # a row of 5 points (sqrt(30 / 5) = 2.4 times row_sigma, with the range 3.4) counts as twice: a quarter
    sparse = replace(line, point_count=np.where(forward > 9.0, 5.0, 200.0))
    assert fit_line(sparse, replace(settings, stereo=True)).sigma[-1] == pytest.approx(
        settings.row_sigma * math.sqrt(6.0 * 1.9))
    capped = fit_line(sparse, replace(settings, stereo=True))
    assert abs(capped.lateral[0]) < abs(stereo.lateral[0])
    # 1 cm off instead, within the Huber limit (1.345 cm), the fit is weighted least squares
    small = np.where(forward > 9.0, 0.01, 0.0)
    by_hand = np.polyval(np.polyfit(forward, small, 1, w=np.sqrt(weights)), forward)  # polyfit weighs residuals
    fitted = fit_line(replace(line, lateral=small, lateral_raw=small), replace(settings, stereo=True))
    np.testing.assert_allclose(fitted.lateral, by_hand, atol=1e-12)
    # the paper's moving average gives the rows their sigma too (they reach the controller)
    assert fit_line(line, DetectorSettings.paper()).sigma is not None
    assert run(RidgeScene().lattice(0.05, 0.05), DetectorSettings()).centerline.sigma.shape == (6,)


def test_shadowed_rows_compare_the_crest_cells_with_the_ground_beside():
    cells = np.arange(-1.6, 1.7, 0.4)  # 9 cells of 0.4 m
    counts = np.array([
        [20, 20, 20, 2, 3, 2, 20, 20, 20],  # crest 7 / 3 a cell, ground 20: 0.12 of it
        [20, 20, 30, 40, 40, 40, 30, 20, 20],  # a windrow seen: more points than the ground
        [20, 20, 20, 8, 8, 8, 20, 20, 20],  # 0.4 of the ground: sparse, not hidden
        [0, 0, 0, 0, 3, 0, 0, 0, 0],  # no ground points to compare with
    ])
    np.testing.assert_array_equal(shadowed_rows(counts, np.zeros(4), cells, 0.3), [True, False, False, False])
    # crest: the cells within 0.6 m of the centre (0.4-1.2 here), ground: 1.2 m or more (-1.6 ... -0.4)
    np.testing.assert_array_equal(shadowed_rows(counts[:1], np.array([0.8]), cells, 0.3), [False])
    assert not shadowed_rows(counts, np.zeros(4), cells, 0.0).any()


def test_row_in_shadow_is_given_by_the_fit():
    # The 8-9 m row hidden behind a nearer part of the windrow (as a taller lump hides a lower
    # wide one from the Ouster): no points on it but a sparse patch of its left flank, one in
    # seven, 0.1-0.7 m left of the centre; the ground beside shows. Its centroid leans to the
    # patch (measured 4.9 cm); kept as a residual that is the row's point. In shadow, the fit of
    # the rows either side gives it (measured 0.6 cm: the Huber fit still leans a little to it).
    scene = RidgeScene(offset=0.1, width=1.6)
    points = scene.lattice(0.05, 0.05)
    across = points[:, 0] - scene.offset
    hidden = (points[:, 1] >= 8.0) & (points[:, 1] < 9.0) & (np.abs(across) < 1.2)
    patch = (across > -0.7) & (across < -0.1) & (np.arange(len(points)) % 7 == 0)
    points = points[~hidden | patch]
    line = run(points, POINTS).centerline
    np.testing.assert_array_equal(line.shadowed, line.forward == 8.5)
    assert line.lateral_raw[line.shadowed][0] - scene.offset < -0.03
    np.testing.assert_allclose(line.lateral, scene.offset, atol=0.01)
    kept = run(points, DetectorSettings(shadow_point_ratio=0.0)).centerline
    assert not kept.shadowed.any()
    assert kept.lateral[line.shadowed][0] - scene.offset < -0.03
    assert not run(points, DetectorSettings(centerline_fit='moving_average')).centerline.shadowed.any()


def test_few_rows_fall_back_to_a_line_or_the_centroids():
    short = RidgeScene(offset=0.2, forward_span=(2.0, 6.0)).lattice(0.05, 0.05)  # rows 4.5 and 5.5
    line = run(short, DetectorSettings.paper(centerline_fit='quadratic')).centerline
    np.testing.assert_allclose(line.lateral, line.lateral_raw, atol=1e-9)
    single = RidgeScene(offset=0.2, forward_span=(2.0, 5.0)).lattice(0.05, 0.05)
    assert len(run(single, DetectorSettings.paper(centerline_fit='line')).centerline) == 1


@pytest.mark.parametrize(('values', 'window', 'expected'), [
    ([1.0, 2.0], 5, [1.0, 2.0]),  # fewer than three: unchanged
    ([0.0, 3.0, 6.0, 9.0], 3, [1.5, 3.0, 6.0, 7.5]),
    ([0.0, 3.0, 6.0, 9.0], 2, [1.5, 3.0, 6.0, 7.5]),  # even window widened to 3
    ([0.0, 3.0, 6.0, 9.0, 12.0], 5, [3.0, 4.5, 6.0, 7.5, 9.0]),
    ([1.0, 5.0, 2.0], 1, [1.0, 5.0, 2.0]),
])
def test_moving_average(values, window, expected):
    np.testing.assert_allclose(moving_average(np.array(values), window), expected)


# ----- against the port of the reference node -------------------------------------------

def reference_params(settings: DetectorSettings) -> dict:
    return asdict(settings)


def assert_matches_reference(points: np.ndarray, settings: DetectorSettings) -> None:
    points = points.astype(np.float32)
    expected_line, expected_ridge = reference_centerline(points, reference_params(settings))
    detection = detect(points, IDENTITY, settings)
    got = detection.centerline.xyz()
    assert len(got) == len(expected_line)
    if expected_line:
        np.testing.assert_allclose(got, np.array(expected_line), atol=1e-9)
    ridge = detection.ridge_points
    assert ridge.shape[0] == len(expected_ridge)
    if expected_ridge:
        np.testing.assert_allclose(ridge, np.array(expected_ridge, dtype=np.float32), atol=0)


SWEEP = [
    DEFAULT,
    DetectorSettings.paper(use_median=True),
    DetectorSettings.paper(x_grid_resolution=0.2, y_grid_resolution=0.5, smoothing_window=4),
    DetectorSettings.paper(height_threshold_percentile=0.8, min_points_per_cell=10, ridge_keep_percent=10.0),
    DetectorSettings.paper(height_threshold_percentile=0.0, smoothing_window=1, ridge_keep_percent=100.0),
    DetectorSettings.paper(x_grid_resolution=1.0, y_grid_resolution=1.0, x_min=-3.3, x_max=2.9, y_min=3.7, y_max=11.2),
]


@pytest.mark.parametrize('settings', SWEEP, ids=range(len(SWEEP)))
def test_random_scenes_match_the_reference(settings):
    rng = np.random.default_rng(11)
    for _ in range(3):
        scene = RidgeScene(offset=rng.uniform(-1, 1), heading=rng.uniform(-0.2, 0.2),
                           curvature=rng.uniform(-0.02, 0.02), width=rng.uniform(1.0, 2.0),
                           height=rng.uniform(0.2, 0.6), ground_noise=0.02)
        assert_matches_reference(scene.scatter(20_000, rng), settings)


@pytest.mark.parametrize('settings', SWEEP[:3], ids=range(3))
def test_real_frames_match_the_reference(real_dir, settings):
    from windrow_centerline.io.pcd import read_pcd  # noqa: PLC0415
    from windrow_centerline.io.urdf import load_urdf  # noqa: PLC0415

    tree = load_urdf(real_dir / 'vario700_sensorrig_msa.urdf')
    for name, frame in (('ouster_frame_000.pcd', 'os_sensor'), ('zed2i_frame_000.pcd', 'zed_left_camera_frame')):
        points = read_pcd(real_dir / name).xyz()
        in_vehicle = tree.transform('base_link', frame).apply(points)
        assert_matches_reference(in_vehicle, settings)
        # and the transform inside the detector changes nothing beyond float32 rounding
        direct = detect(points, tree.transform('base_link', frame), settings).centerline
        np.testing.assert_allclose(direct.xyz(), detect(in_vehicle, IDENTITY, settings).centerline.xyz(), atol=1e-4)


def test_the_ground_line_is_only_made_where_the_settings_use_it():
    points = RidgeScene(offset=0.2, ground_noise=0.01).scatter(20_000, np.random.default_rng(5)).astype(np.float32)
    paper = detect(points, IDENTITY, DetectorSettings.paper())
    assert len(paper.centerline) and paper.centerline.crest is None and paper.row_tilt is None
    improved = detect(points, IDENTITY, DetectorSettings())
    assert improved.centerline.crest is not None and np.all(improved.centerline.crest > 0.2)
    assert improved.row_tilt is not None and improved.row_tilt.shape == (DEFAULT.forward_cells,)
    # a LiDAR cloud whose tilts no stereo sensor takes lends none
    assert detect(points, IDENTITY, replace(DetectorSettings(), stereo_ground_model='grid_slope')).row_tilt is None


@pytest.mark.parametrize('degree', [1, 2])
def test_robust_fit_solves_as_least_squares_and_survives_rows_at_one_position(degree):
    rng = np.random.default_rng(3)
    x = np.linspace(4.5, 9.5, 6)
    y = 0.1 + 0.02 * x - (0.003 * x * x if degree == 2 else 0.0) + rng.normal(0, 1e-3, x.size)
    # no row beyond the 1 cm floor of the reweighting: the plain least-squares polynomial
    np.testing.assert_allclose(robust_polyfit(x, y, degree), np.polyfit(x, y, degree), atol=1e-9)
    # every row at one forward position: the normal equations are singular, the minimum-norm answer
    flat = robust_polyfit(np.full(5, 6.5), np.full(5, 0.2), degree)
    assert np.all(np.isfinite(flat)) and np.polyval(flat, 6.5) == pytest.approx(0.2)


def _counting(monkeypatch, module, name: str) -> list:
    """Calls of ``module.name`` from now on, one entry each."""
    calls, real = [], getattr(module, name)
    monkeypatch.setattr(module, name, lambda *args, **kwargs: calls.append(1) or real(*args, **kwargs))
    return calls


@pytest.mark.parametrize('bad_row', [False, True])
def test_robust_fit_stops_once_its_weights_repeat(monkeypatch, bad_row):
    # Weights that repeat give the same coefficients again, so the fit stops there: its answer
    # is that of every iteration run (np.array_equal never true runs them all).
    rng = np.random.default_rng(5)
    x = np.linspace(4.5, 9.5, 8)
    y = 0.1 + 0.02 * x + rng.normal(0, 0.005, x.size)
    y[3] += 0.3 if bad_row else 0.0
    fits = _counting(monkeypatch, fit_module, '_weighted_polyfit')
    stopped = robust_polyfit(x, y, 2, iterations=6)
    n_stopped = len(fits)
    monkeypatch.setattr(np, 'array_equal', lambda *args, **kwargs: False)
    every = robust_polyfit(x, y, 2, iterations=6)
    np.testing.assert_array_equal(stopped, every)
    assert len(fits) - n_stopped == 7
    # clean rows keep the first fit's weights (all 1): one fit; a bad row's weight moves with every fit
    assert n_stopped == (7 if bad_row else 1)


def test_ground_refits_stop_once_their_cells_repeat(monkeypatch):
    # The same lowest cells give the same lines again, so the refits stop there: the ground is
    # that of every refit run.
    scene = RidgeScene(offset=0.2, cross_slope=0.04)
    grid = build_grid(region_points(scene.lattice(0.05, 0.05).astype(np.float32), IDENTITY, POINTS), POINTS)
    usable, cells = grid.counts >= POINTS.min_points_per_cell, POINTS.lateral_centres
    lines = _counting(monkeypatch, ground_module, '_row_lines')
    stopped = ground_module.row_ground(grid.heights, usable, cells, refits=4)
    n_stopped = len(lines)
    monkeypatch.setattr(np, 'array_equal', lambda *args, **kwargs: False)
    every = ground_module.row_ground(grid.heights, usable, cells, refits=4)
    np.testing.assert_array_equal(stopped, every)
    assert len(lines) - n_stopped == 5 and n_stopped < 5


def test_settings_sharing_a_clouds_first_pass_give_what_each_gives_alone():
    # A sweep runs its settings on one cloud with one grids dict: the grid and the grounds made
    # from it are shared by the settings they do not depend on, and each setting's line must be
    # what it is alone, to the bit. min_points_per_cell changes the grounds (a ground of its own).
    scene = RidgeScene(offset=0.3, width=1.6)
    points = scene.lattice(0.05, 0.05).astype(np.float32)
    points[:, 2] += 0.02 * points[:, 0]  # a cross slope, so the grounds are not all zero
    sparse = (points[:, 0] > 1.0) & (np.arange(len(points)) % 97 != 0)  # cells of 1-2 points there:
    points = points[~sparse]  # unusable at min_points_per_cell 3, ground at 1
    sweep = [DetectorSettings(height_threshold_percentile=p, min_ridge_height=h, min_points_per_cell=m,
                              ground_model=g)
             for p in (0.3, 0.6) for h in (0.05, 0.15) for m in (1, 3) for g in ('row_line', 'grid_slope')]
    grids: dict = {}
    for settings in sweep:
        shared = detect(points, IDENTITY, settings, grids=grids).centerline
        alone = detect(points, IDENTITY, settings).centerline
        assert len(alone) >= 4
        for name in ('rows', 'lateral', 'forward', 'lateral_raw', 'sigma', 'crest'):
            np.testing.assert_array_equal(getattr(shared, name), getattr(alone, name), err_msg=name)
    (first_pass,) = grids.values()  # one grid for all of them
    assert sorted(first_pass.grounds) == [('line', 1), ('line', 3), ('slope', 1), ('slope', 3)]
    assert not any(ground.flags.writeable for ground in first_pass.grounds.values())  # no setting changes them
