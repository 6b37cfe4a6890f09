"""The windrow mapped from the pose (evaluation/mapping.py, poses.py): on a synthetic drive whose
windrow, pose and lines are known exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from windrow_centerline.evaluation.mapping import StampedLine, map_drive, map_error, place_frames
from windrow_centerline.poses import PoseTrack, frame_yaw_of_heading, quaternion_yaw, to_world

FORWARD = np.arange(4.0, 10.01, 0.5)  # the rows ahead, as the grid gives them


def windrow_x(north: np.ndarray) -> np.ndarray:
    """The true windrow: a gentle bend east of north."""
    return 1.5 * np.sin(north / 25.0)


def drive(seconds: float = 30.0, rate: float = 20.0, speed: float = 2.5, offset: float = 0.05) -> PoseTrack:
    """base_link (y forward) driving north along the windrow, ``offset`` to its right."""
    times = np.arange(0.0, seconds, 1.0 / rate)
    north = speed * times
    heading = np.arctan2(1.0, (1.5 / 25.0) * np.cos(north / 25.0))  # the windrow's direction from east
    east = windrow_x(north) + offset * np.sin(heading)  # to the right of a northward course: +east
    north = north - offset * np.cos(heading)
    return PoseTrack(times, np.column_stack([east, north, np.zeros_like(east)]),
                     frame_yaw_of_heading(heading, 'y'), 'odom', 'synthetic')


def true_line(track: PoseTrack, stamp: float) -> np.ndarray:
    """The windrow's points at FORWARD ahead, in base_link at ``stamp`` (found by walking its course)."""
    position, yaw, _ = track.at(np.array([stamp]), 1.0)
    c, s = math.cos(yaw[0]), math.sin(yaw[0])
    north = np.linspace(position[0, 1], position[0, 1] + 12.0, 2400)
    world = np.column_stack([windrow_x(north), north])
    local = np.column_stack([c * (world[:, 0] - position[0, 0]) + s * (world[:, 1] - position[0, 1]),
                             -s * (world[:, 0] - position[0, 0]) + c * (world[:, 1] - position[0, 1])])
    lateral = np.interp(FORWARD, local[:, 1], local[:, 0])
    return np.column_stack([lateral, FORWARD, np.zeros_like(FORWARD)])


def frames(track: PoseTrack, noise: float, seed: int = 0, rate: float = 18.0, sensor: str = 'ouster') -> list[StampedLine]:
    rng = np.random.default_rng(seed)
    out = []
    for stamp in np.arange(0.05, track.times[-1] - 0.05, 1.0 / rate):
        line = true_line(track, stamp)
        line[:, 0] += rng.normal(0.0, noise, line.shape[0])
        out.append(StampedLine(sensor, float(stamp), line))
    return out


def test_the_track_is_interpolated_and_knows_its_gaps():
    track = PoseTrack(np.array([0.0, 1.0, 3.0]), np.array([[0.0, 0, 0], [1.0, 0, 0], [3.0, 0, 0]]),
                      np.array([0.0, 0.5, 1.0]), 'odom', 'test')
    position, yaw, known = track.at(np.array([0.5, 2.0, -1.0, 3.0]), max_gap=1.5)
    assert known.tolist() == [True, False, False, True]
    np.testing.assert_allclose(position[0], [0.5, 0, 0])
    assert yaw[0] == pytest.approx(0.25) and yaw[3] == pytest.approx(1.0)
    with pytest.raises(ValueError, match='increase'):
        PoseTrack(np.array([0.0, 0.0]), np.zeros((2, 3)), np.zeros(2), 'odom', 'test')


def test_points_go_into_the_world_by_the_yaw():
    # y forward, heading north: base_link's x (right) points east, its yaw 0
    assert frame_yaw_of_heading(np.array(math.pi / 2), 'y') == pytest.approx(0.0)
    assert quaternion_yaw(0.0, 0.0, math.sin(0.3), math.cos(0.3)) == pytest.approx(0.6)
    world = to_world(np.array([[1.0, 2.0, 0.5]]), np.array([10.0, 20.0, 1.0]), math.pi / 2)
    np.testing.assert_allclose(world, [[8.0, 21.0, 1.5]])


def test_exact_lines_map_the_windrow_and_agree_to_the_millimetre():
    track = drive()
    mapped = map_drive(track, frames(track, noise=0.0))
    world = mapped.windrow.world()
    assert world.shape[0] > 250  # 75 m of windrow at a point every 0.25 m
    np.testing.assert_allclose(world[:, 0], windrow_x(world[:, 1]), atol=0.002)
    assert mapped.consistency['ouster']['all']['rmse_m'] < 0.001
    # driven 5 cm right of the windrow: offset -5 cm (positive is left of it)
    assert mapped.vehicle['rmse_m'] == pytest.approx(0.05, abs=0.003) and mapped.vehicle['poses'] > 400


def test_consistency_is_the_lines_noise_and_the_map_its_consensus():
    track = drive()
    mapped = map_drive(track, frames(track, noise=0.01) + frames(track, noise=0.02, seed=1, rate=23.0, sensor='zed'))
    figures = mapped.consistency
    # each row's distance to the map: its own noise, hardly any of it in the map (a median of ~50 rows)
    assert figures['ouster']['all']['rmse_m'] == pytest.approx(0.01, rel=0.15)
    assert figures['zed']['all']['rmse_m'] == pytest.approx(0.02, rel=0.15)
    assert set(figures['zed']) == {'4-6 m', '6-8 m', '8-10 m', 'all'}
    truth = [StampedLine('truth', f.stamp, true_line(track, f.stamp)) for f in frames(track, 0.0)[::5]]
    assert map_error(mapped.windrow, track, truth)['rmse_m'] < 0.004


def test_a_heading_error_shows_as_far_rows_off_the_map():
    track = drive()
    lines = frames(track, noise=0.0)
    skewed = PoseTrack(track.times, track.position, track.yaw + np.where(track.times % 10 < 5, 1, -1) * math.radians(0.3),
                       'odom', 'skewed')
    figures = map_drive(skewed, lines).consistency['ouster']
    # a heading off by 0.3 deg puts a row d ahead 0.3 deg x d off: the far band the most
    assert figures['8-10 m']['rmse_m'] > figures['4-6 m']['rmse_m'] > 0.003


def test_frames_in_a_pose_gap_or_outside_the_pose_are_counted_not_placed():
    track = drive(seconds=10.0)
    keep = (track.times < 4.0) | (track.times > 5.0)  # a 1 s gap
    gappy = PoseTrack(track.times[keep], track.position[keep], track.yaw[keep], 'odom', 'gappy')
    lines = frames(track, 0.0) + [StampedLine('ouster', 50.0, true_line(track, 9.0)), StampedLine('ouster', 2.0, np.empty((0, 3)))]
    rows = place_frames(gappy, lines, max_gap=0.5)
    stamps = np.array([f.stamp for f in lines[:-2]])
    last, first = gappy.times[gappy.times < 4.5].max(), gappy.times[gappy.times > 4.5].min()  # the poses either side
    in_gap = int(np.count_nonzero((stamps > last) & (stamps < first)))
    assert in_gap >= 18 and rows.skipped == {'in a pose gap over 0.5 s': in_gap, 'outside the pose': 1, 'no line': 1}
    assert rows.frames['ouster'] == len(lines) - 2 - in_gap


def _error_to_truth(track: PoseTrack, mapped, rate: float) -> float:
    truth = [StampedLine('truth', f.stamp, true_line(track, f.stamp)) for f in frames(track, 0.0, rate=rate)]
    return map_error(mapped.windrow, track, truth)['rmse_m']


@pytest.mark.parametrize('speed_kmh, rate', [(20.0, 10.0), (20.0, 5.0), (3.0, 5.0)])
def test_a_sparse_drive_is_binned_by_its_rows_and_mapped(speed_kmh, rate):
    """Frames up to 1.1 m apart (20 km/h at 5 Hz): each bin holds rows enough for their scatter."""
    track = drive(speed=speed_kmh / 3.6)
    mapped = map_drive(track, frames(track, noise=0.013, rate=rate))
    binning = mapped.windrow.binning
    assert binning.scatter_m == pytest.approx(0.013, rel=0.2)
    assert 0.25 <= binning.bin_m <= 0.5 and binning.min_rows >= 4
    known = np.isfinite(mapped.windrow.offset)
    assert np.ptp(mapped.windrow.station[known]) > 0.8 * speed_kmh / 3.6 * 30.0
    assert _error_to_truth(track, mapped, rate) < 0.01


def test_a_dense_drive_keeps_the_finest_bin():
    track = drive()
    binning = map_drive(track, frames(track, noise=0.01)).windrow.binning
    assert binning.bin_m == 0.25 and binning.min_rows == 3  # (1.25 x 1 cm / 0.75 cm)^2 = 2.8
    assert binning.rows_per_m > 50


def test_noisier_rows_need_more_of_them_a_point():
    track = drive()
    quiet = map_drive(track, frames(track, noise=0.01)).windrow.binning
    noisy = map_drive(track, frames(track, noise=0.025)).windrow.binning
    assert noisy.min_rows > 2 * quiet.min_rows


def test_a_stretch_without_frames_is_a_gap_in_the_map_not_its_end():
    track = drive()
    lines = [f for f in frames(track, noise=0.01) if not 12.0 <= f.stamp <= 18.0]  # 15 m unseen
    windrow = map_drive(track, lines).windrow
    assert windrow.binning.bin_m == 0.25  # the gap does not coarsen the map around it
    known = np.isfinite(windrow.offset)
    stations = windrow.station[known]
    assert stations.min() < 20.0 and stations.max() > 60.0
    gaps = np.diff(stations)
    assert gaps.max() > 5.0 and np.count_nonzero(gaps > windrow.binning.max_gap_m) == 1
    assert np.isnan(windrow.offset_at(np.array([40.0])))[0]  # not interpolated across it


def test_too_thin_a_drive_says_how_far_apart_its_rows_are_and_what_to_change():
    track = drive(speed=20 / 3.6)
    lines = [StampedLine(f.sensor, f.stamp, f.line[::4]) for f in frames(track, noise=0.01, rate=0.5)]  # 1 row in 4
    mapped = map_drive(track, lines)
    assert not np.isfinite(mapped.windrow.offset).any()
    message = mapped.windrow.binning.too_thin(len(lines))
    assert message.startswith(f'{len(lines)} frames placed, their rows ')
    spacing = float(message.split('their rows ')[1].split(' m apart')[0])
    assert spacing == pytest.approx(20 / 3.6 * 2 / 4, rel=0.3)  # 4 rows every 11.1 m of drive
    assert 'record at a higher rate or with shorter grid rows, or map with --bin ' in message
    suggested = float(message.rsplit('--bin ', 1)[1])
    assert np.isfinite(map_drive(track, lines, bin_m=suggested).windrow.offset).any()


def test_the_truth_is_placed_on_the_rig_s_forward_axis():
    track = drive(seconds=10.0)
    mapped = map_drive(track, frames(track, noise=0.0))
    truth = [StampedLine('truth', f.stamp, true_line(track, f.stamp)) for f in frames(track, 0.0)[::5]]
    x_forward_track = PoseTrack(track.times, track.position, track.yaw + math.pi / 2, 'odom', 'x forward')
    x_forward = [StampedLine(f.sensor, f.stamp, np.column_stack([f.line[:, 1], -f.line[:, 0], f.line[:, 2]]))
                 for f in truth]
    assert map_error(mapped.windrow, x_forward_track, x_forward, forward_axis='x')['rmse_m'] < 0.002
