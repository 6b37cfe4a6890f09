"""The detector against geometry (answers known from the scene) and against a literal port
of the reference C++ node (test/reference_port.py)."""

from __future__ import annotations

from dataclasses import asdict
import math

from detection_scenes import DEFAULT, IDENTITY, POINTS, run
import numpy as np
import pytest
from reference_port import reference_centerline

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.detector import detect, shadowed_rows, with_neighbours
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.synthetic import RidgeScene, to_vehicle_axes


def test_forward_axis_x_is_the_same_detector_turned():
    points = RidgeScene(offset=0.4, heading=0.05).lattice(0.05, 0.05)
    along_y = run(points).centerline
    rep103 = DetectorSettings.paper(forward_axis='x', x_min=4.0, x_max=10.0, y_min=-2.0, y_max=2.0,
                              x_grid_resolution=1.0, y_grid_resolution=0.4)
    along_x = run(to_vehicle_axes(points, 'x'), rep103).centerline
    np.testing.assert_allclose(along_x.lateral, along_y.lateral, atol=1e-6)
    np.testing.assert_allclose(along_x.xyz()[:, [1, 0, 2]], along_y.xyz(), atol=1e-6)
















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










def test_second_pass_keeps_the_neighbours_the_first_saw_per_row():
    # The second pass sees no neighbour (its points stop 2 m from the line): each of its rows
    # takes the ridges and neighbour the first pass found in that row; a row the first pass did
    # not have keeps its own.
    def line(rows, ridges, neighbour):
        zero = np.zeros(len(rows))
        return Centerline(rows=np.array(rows), forward=zero + 5.0, lateral=zero, height=zero, lateral_raw=zero,
                          forward_axis='y', forward_raw=zero, point_count=zero, crest=zero, ridge_count=np.array(ridges),
                          neighbour=np.array(neighbour, dtype=np.float64), shadowed=np.zeros(len(rows), dtype=bool))

    first = line([0, 2, 3], [2, 2, 1], [-3.4, -3.5, np.nan])
    kept = with_neighbours(line([0, 1, 3, 4], [1, 1, 1, 1], [np.nan] * 4), first)
    np.testing.assert_array_equal(kept.ridge_count, [2, 1, 1, 1])
    np.testing.assert_array_equal(kept.neighbour, [-3.4, np.nan, np.nan, np.nan])
    np.testing.assert_array_equal(kept.rows, [0, 1, 3, 4])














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
