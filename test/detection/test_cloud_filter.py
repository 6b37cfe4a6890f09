"""The cloud filter (a stereo sensor's: alpha, range, isolated points) on crafted clouds, and on the
simulator's raw ZED clouds against the truth."""

from __future__ import annotations

import numpy as np
import pytest

from windrow_centerline.detection.cloud_filter import filter_region, isolated
from windrow_centerline.detection.detector import detect
from windrow_centerline.detection.grid import region_points
from windrow_centerline.evaluation.metrics import FrameErrors
from windrow_centerline.evaluation.settings_accuracy import scenario_frame_errors
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import FLOAT32, UINT32, CloudField, CloudLayout, alpha_view, encode_points, xyz_view
from windrow_centerline.params import CloudFilter
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.synthetic import zed_cloud

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_cloud_filter')

ON = CloudFilter(enabled=True, voxel=0.15, min_points=2, max_range=12.0)


def test_each_step_removes_what_it_names():
    def lattice(lateral, forward):  # points every 3 cm: every 15 cm voxel they touch holds several
        x, y = np.meshgrid(np.arange(*lateral, 0.03), np.arange(*forward, 0.03))
        return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 0.1)])

    # a dense patch on the grid (kept), one lone point on it, a dense patch 13.5-14 m from the sensor
    dense, far = lattice((-1, 1), (5, 7)), lattice((-1, 1), (9.5, 10))
    lone = np.array([[1.5, 7.5, 0.2]])
    points = np.concatenate([dense, lone, far]).astype(np.float32)
    n_dense, n_far = dense.shape[0], far.shape[0]
    alpha = np.full(points.shape[0], 255, np.uint8)
    alpha[:100] = 254  # not full: dropped, however dense
    settings = DetectorSettings()
    mount = RigidTransform(np.eye(3), np.array([0.0, -4.0, 0.0]))  # the sensor 4 m behind base_link
    sensor_points = points - mount.translation.astype(np.float32)
    region = region_points(sensor_points, mount, settings, with_index=True)
    kept, counts = filter_region(region, ON, mount, (0, 1), alpha)
    assert (counts.near_grid, counts.alpha, counts.range, counts.isolated) == (points.shape[0], 100, n_far, 1)
    assert kept.points.shape[0] == points.shape[0] - counts.removed
    np.testing.assert_allclose(kept.points, points[100:n_dense], atol=1e-6)  # in cloud order, as the region had them
    # no alpha (a cloud without colour): the same, less that step
    _, counts = filter_region(region_points(sensor_points, mount, settings), ON, mount, (0, 1))
    assert (counts.alpha, counts.range, counts.isolated) == (0, n_far, 1)
    # 0: no range limit
    _, counts = filter_region(region, CloudFilter(True, 0.15, 2, 0.0), mount, (0, 1), alpha)
    assert (counts.range, counts.isolated) == (0, 1)


def test_isolated_counts_voxels_exactly_on_any_span():
    pair = [[0.01, 0.01, 0.01], [0.1, 0.1, 0.1]]  # one voxel of 0.15 m
    points = np.array([*pair, [0.2, 0.0, 0.0], [450.02, -299.98, 45.02], [450.1, -299.9, 45.1]])
    columns = [points[:, k].copy() for k in range(3)]
    np.testing.assert_array_equal(isolated(columns, 0.15, 2), [False, False, True, False, False])
    np.testing.assert_array_equal(isolated(columns, 0.15, 3), [True] * 5)
    # a span too long for one table is counted by sorting, with the same answer
    np.testing.assert_array_equal(isolated(columns, 0.001, 1), [False] * 5)
    np.testing.assert_array_equal(isolated(columns, 0.001, 2), [True] * 5)


def test_alpha_is_the_packed_colours_top_byte_in_either_byte_order():
    points = np.zeros((3, 3), np.float32)
    layout, data = zed_cloud(points, alpha=np.array([255, 7, 0], np.uint8))
    np.testing.assert_array_equal(alpha_view(layout, data).ravel(), [255, 7, 0])
    fields = (CloudField('x', 0, FLOAT32), CloudField('y', 4, FLOAT32), CloudField('z', 8, FLOAT32), CloudField('rgba', 12, UINT32))
    values = np.array([0xFF102030, 0x01102030], np.uint32)
    big = np.zeros(2, dtype=np.dtype({'names': ['rgba'], 'formats': ['>u4'], 'offsets': [12], 'itemsize': 16}))
    big['rgba'] = values
    layout = CloudLayout(fields, 16, 32, 1, 2, True)
    np.testing.assert_array_equal(alpha_view(layout, big.tobytes()).ravel(), [255, 1])
    little = CloudLayout.packed(fields, 16, 1, 2)
    data = encode_points(fields, 16, {'x': np.zeros(2), 'y': np.zeros(2), 'z': np.zeros(2), 'rgba': values})
    np.testing.assert_array_equal(alpha_view(little, data).ravel(), [255, 1])
    assert alpha_view(CloudLayout.packed(fields[:3], 12, 1, 2), bytes(24)) is None  # no colour: no alpha step


def test_a_cloud_that_came_filtered_is_left_as_it_is():
    # the simulator's ZED cloud has had the dataset's filter (every point at full alpha): the
    # default filter leaves it as it came, the line exactly the unfiltered one; the same points
    # without a colour field (nothing tells) get every step, and with the dataset's own values
    # (15 cm voxels, 2 points, in the sensor's frame as that filter ran) that is a no-op on the line
    from windrow_centerline.io.urdf import load_urdf  # noqa: PLC0415
    from windrow_centerline.resources import DEFAULT_URDF, config_file  # noqa: PLC0415
    from windrow_centerline.sim.frames import sensor_cloud, zed_model_for  # noqa: PLC0415

    layout, data = sensor_cloud(build('straight', 2.0, seed=3), 'zed', 1.0, model=zed_model_for(60_000))
    mount = load_urdf(config_file(DEFAULT_URDF)).transform('base_link', 'zed_left_camera_frame')
    default = DetectorSettings().for_sensor('zed')
    dataset = DetectorSettings.from_values({'zed.filter_voxel': 0.15, 'zed.filter_min_points': 2}).for_sensor('zed')
    off = DetectorSettings.from_values({'zed.filter': False}).for_sensor('zed')
    points, alpha = xyz_view(layout, data), alpha_view(layout, data)
    plain = detect(points, mount, off, alpha=alpha)
    came = detect(points, mount, default, alpha=alpha)
    assert came.filtered.came_filtered and came.filtered.removed == 0 and plain.filtered is None
    np.testing.assert_array_equal(came.centerline.lateral, plain.centerline.lateral)
    colourless = detect(points, mount, default, alpha=None).filtered
    assert not colourless.came_filtered and colourless.isolated > 0
    again = detect(points, mount, dataset, alpha=None)
    assert again.filtered.removed_share < 0.01
    np.testing.assert_allclose(again.centerline.lateral, plain.centerline.lateral, atol=0.002)


@pytest.fixture(scope='module')
def raw_and_filtered():
    """ZED errors on two scenarios and seeds: the filtered clouds as they are (the dataset's), and
    the raw ones with the node's filter (the defaults) and without (the Ouster's clouds lend the
    ground as in the node)."""
    on, off = DetectorSettings(), DetectorSettings.from_values({'zed.filter': False})
    out = {key: FrameErrors() for key in ('filtered', 'raw on', 'raw off')}
    for name in ('straight', 'curve'):
        for seed in (30, 31):
            scenario = build(name, 20.0, seed)
            times = np.linspace(0, 20, 8)
            (clean,) = scenario_frame_errors(scenario, [off], times, seed)
            raw_on, raw_off = scenario_frame_errors(scenario, [on, off], times, seed, observation='raw_stereo')
            out['filtered'].extend(clean['zed'])
            out['raw on'].extend(raw_on['zed'])
            out['raw off'].extend(raw_off['zed'])
    return {key: errors.summary(len(errors.errors)) for key, errors in out.items()}


@pytest.mark.slow  # two scenarios and seeds rendered, raw and filtered
def test_on_raw_clouds_the_filter_gives_the_filtered_clouds_accuracy(raw_and_filtered):
    # raw clouds filtered by the node: within 10 % of the clouds the dataset's filter gave; the
    # artifacts left in (the filter off) are the windrow's error many times over
    filtered, on, off = (raw_and_filtered[k]['rmse'] for k in ('filtered', 'raw on', 'raw off'))
    assert on <= 1.1 * filtered, (on, filtered)
    assert off > 5 * filtered, (off, filtered)
