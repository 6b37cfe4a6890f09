"""The centroid stage (detection/centroid.py): each row's height-weighted lateral centroid, of cells or of points."""

from __future__ import annotations

import math

from detection_scenes import CELLS, POINTS, ROW_CENTRES, run
import numpy as np
import pytest

from windrow_centerline.sim.synthetic import RidgeScene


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


def test_flat_field_gives_no_centerline():
    points = RidgeScene(height=0.0).lattice(0.05, 0.05)
    detection = run(points)
    assert len(detection.centerline) == 0
    assert detection.ridge_points.shape == (0, 3)
    assert detection.points_in_grid > 0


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
