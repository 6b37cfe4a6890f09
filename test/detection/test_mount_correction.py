"""The stereo mount's correction against the LiDAR from ground and centerline, on features made
exactly (a known correction undone), and the node's live mount check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.mount_correction import (
    MIN_GROUND_POINTS,
    GroundPlane,
    MountCheck,
    MountCorrection,
    NoGround,
    combine,
    ground_plane,
    pair_correction,
    refusals,
)
from windrow_centerline.geometry import RigidTransform, rodrigues, rotation_vector
from windrow_centerline.settings import DetectorSettings

SETTINGS = DetectorSettings()  # Vario base_link: x lateral, y forward
AXES = (0, 1)
PIVOT = np.array([0.1, 0.0, 3.0])  # a camera 3 m up over the rear axle
ROWS = np.arange(6)
FORWARD = ROWS + 4.5


def field(slope_lateral: float = 0.01, slope_forward: float = -0.02, step: float = 0.1) -> np.ndarray:
    """Ground points (a plane) from -4 to 4 m across and 4 to 10 m ahead, with a windrow 0.4 m high
    along x = 0.2 + 0.04 y."""
    x, y = np.meshgrid(np.arange(-4.0, 4.0, step), np.arange(4.0, 10.0, step))
    x, y = x.ravel(), y.ravel()
    z = slope_lateral * x + slope_forward * y + 0.4 * np.clip(1.0 - ((x - 0.2 - 0.04 * y) / 0.7) ** 2, 0.0, None)
    return np.column_stack([x, y, z])


def line_on(points: np.ndarray) -> Centerline:
    """A centerline with one point per row at the given (lateral, forward, height)."""
    return Centerline(rows=ROWS.copy(), forward=points[:, 1].copy(), lateral=points[:, 0].copy(),
                      height=points[:, 2].copy(), lateral_raw=points[:, 0].copy())


def windrow_line() -> np.ndarray:
    return np.column_stack([0.2 + 0.04 * FORWARD, FORWARD, 0.4 + 0.01 * (0.2 + 0.04 * FORWARD) - 0.02 * FORWARD])


def test_rotation_vector_is_the_inverse_of_rodrigues():
    for vector in (np.array([0.01, -0.02, 0.03]), np.array([0.0, 0.0, 1e-12]), np.array([1.0, -0.5, 2.0])):
        np.testing.assert_allclose(rotation_vector(rodrigues(vector)), vector, atol=1e-12)


def test_the_ground_plane_leaves_the_windrow_out():
    points = field()
    plane = ground_plane(points, SETTINGS)
    assert isinstance(plane, GroundPlane)
    assert (plane.lateral_slope, plane.forward_slope) == pytest.approx((0.01, -0.02), abs=2e-4)
    assert plane.offset == pytest.approx(0.0, abs=3e-3)
    too_few = ground_plane(points[:MIN_GROUND_POINTS // 2], SETTINGS)  # none, not a guess
    assert isinstance(too_few, NoGround) and f'< {MIN_GROUND_POINTS}' in too_few.reason


def test_a_known_correction_is_recovered_from_one_pair():
    # the stereo camera's features are the reference's moved by the inverse of a known correction:
    # the pair's estimate undoes it exactly
    truth = MountCorrection(math.radians(1.0), math.radians(1.5), math.radians(2.0), 0.05, 0.10)
    wrong = truth.motion(PIVOT, AXES).inverse()
    reference_points, reference_line = field(), line_on(windrow_line())
    stereo_points, stereo_line = wrong.apply(reference_points), line_on(wrong.apply(windrow_line()))
    estimate = pair_correction(ground_plane(reference_points, SETTINGS, reference_line),
                               ground_plane(stereo_points, SETTINGS, stereo_line), reference_line, stereo_line,
                               PIVOT, SETTINGS)
    assert estimate.correction is not None
    np.testing.assert_allclose(estimate.correction.vector(), truth.vector(), atol=2e-4)
    assert estimate.ground_offset < -0.05  # before: the stereo ground lies below
    # a correct mount is left alone
    kept = pair_correction(ground_plane(reference_points, SETTINGS, reference_line),
                           ground_plane(reference_points, SETTINGS, reference_line), reference_line, reference_line,
                           PIVOT, SETTINGS)
    np.testing.assert_allclose(kept.correction.vector(), 0.0, atol=1e-9)


def test_pairs_without_ground_or_common_rows_are_refused_and_the_median_is_robust():
    line = line_on(windrow_line())
    plane = ground_plane(field(), SETTINGS, line)
    rough = NoGround('ground scatter 9.1 cm > 15 cm')
    assert pair_correction(plane, rough, line, line, PIVOT, SETTINGS).reason == \
        'no ground plane from the stereo cloud: ground scatter 9.1 cm > 15 cm'
    assert '0 rows in both lines' in pair_correction(plane, plane, line, line.take(np.zeros(6, bool)), PIVOT,
                                                     SETTINGS).reason
    good = pair_correction(plane, plane, line, line, PIVOT, SETTINGS)
    # one wild pair (a sensor seeing straw) among five does not move the median
    wild = type(good)(MountCorrection(0.2, 0.2, 0.2, 1.0, 1.0), good.sigma)
    combined = combine([good] * 4 + [wild, pair_correction(plane, rough, line, line, PIVOT, SETTINGS)])
    assert combined.pairs_used == 5 and sum(combined.pairs_refused.values()) == 1
    np.testing.assert_allclose(combined.correction.vector(), 0.0, atol=1e-9)


def test_a_rough_ground_is_refused_with_its_scatter_and_the_refusals_grouped(monkeypatch):
    # ground points scattered about 20 cm (far more than a stereo camera at its specified depth
    # noise gives): no plane, and the reason says by how much; the refusals of several pairs are
    # one reason with the range of its figure
    from windrow_centerline.detection import mount_correction  # noqa: PLC0415

    points = field()
    points[:, 2] += np.random.default_rng(1).normal(0.0, 0.2, points.shape[0])
    rough = ground_plane(points, SETTINGS)
    assert isinstance(rough, NoGround) and rough.reason.startswith('ground scatter ')
    scatter = float(rough.reason.split()[2])
    assert 15.0 < scatter < 25.0 and rough.reason.endswith(f'> {mount_correction.MAX_GROUND_SIGMA * 100:g} cm')
    # a camera at the specification's scatter (14 cm at the grid's far edge, less nearer) has one
    points = field()
    points[:, 2] += np.random.default_rng(2).normal(0.0, 0.005, points.shape[0]) * 2.8 * points[:, 1]
    assert isinstance(ground_plane(points, SETTINGS), GroundPlane)
    line = line_on(windrow_line())
    estimates = [pair_correction(ground_plane(field(), SETTINGS, line), NoGround(f'ground scatter {s} cm > 15 cm'),
                                 line, line, PIVOT, SETTINGS) for s in ('17.2', '16.1', '19.0')]
    assert refusals(estimates) == {'no ground plane from the stereo cloud: ground scatter 16.1-19.0 cm > 15 cm': 3}


def test_the_mount_check_pairs_clouds_of_one_moment_once_a_period():
    # the stereo points moved as a camera pitched 0.02 rad and 10 cm high would see them
    lidar = field()
    tilt = RigidTransform(rodrigues(np.array([0.02, 0.0, 0.0])), np.array([0.0, 0.0, -0.1]))
    identity, empty = RigidTransform.identity(), Centerline.empty()
    stereo = tilt.inverse().apply(lidar)  # seen with the identity mount, it lies as ``tilt`` puts it
    check = MountCheck(['zed'], period=1.0, pairs=5)
    assert not check.on_cloud('zed', 0.0, stereo, tilt, empty, SETTINGS)  # no LiDAR ground yet
    assert check.on_cloud('ouster', 0.0, lidar, identity, empty, SETTINGS)
    assert check.on_cloud('zed', 0.03, stereo, identity, empty, SETTINGS)
    assert not check.on_cloud('zed', 0.04, stereo, identity, empty, SETTINGS)  # that LiDAR cloud is compared
    assert not check.on_cloud('ouster', 0.5, lidar, identity, empty, SETTINGS)  # within the period
    assert not check.on_cloud('zed', 0.5, stereo, identity, empty, SETTINGS)  # 0.5 s from the LiDAR's
    assert check.on_cloud('ouster', 1.0, lidar, identity, empty, SETTINGS)
    assert check.on_cloud('zed', 0.98, stereo, identity, empty, SETTINGS)
    offset, pairs = check.estimate('zed')
    assert pairs == 2
    # what the stereo ground is: the LiDAR's ground plane moved as the stereo points were
    corners = tilt.inverse().apply(np.array([[0.0, 7.0, -0.14], [1.0, 7.0, -0.13], [0.0, 8.0, -0.16]]))
    a, b, c = np.linalg.solve(np.column_stack([np.ones(3), corners[:, 0], corners[:, 1]]), corners[:, 2])
    assert offset.height == pytest.approx(a + b * 0.0 + c * 7.0 - (-0.14), abs=3e-3)
    assert offset.pitch == pytest.approx(math.atan(c) - math.atan(-0.02), abs=5e-4)
    assert offset.roll == pytest.approx(math.atan(b) - math.atan(0.01), abs=5e-4)
    assert offset.pitch == pytest.approx(-0.02, abs=1e-3)  # the stereo ground tilted down by the 0.02 rad
    check.configure(['zed'], 0.0, 5)
    assert not check.on_cloud('ouster', 5.0, lidar, identity, empty, SETTINGS)  # off
