"""Guidance core: fusion weights, the tracker's prediction and gate, look-ahead errors, the
windrow state's hysteresis, several ridges, and no windrow on an empty field."""

from __future__ import annotations

from dataclasses import replace
import functools
import math

import numpy as np
import pytest

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.detector import detect
from windrow_centerline.detection.noise import row_sigmas
from windrow_centerline.evaluation.guidance_truth import follow, guidance_summary, scenario_frames
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.follower import Follower
from windrow_centerline.guidance.fusion import fuse
from windrow_centerline.guidance.tracked_line import GridRows, lookahead
from windrow_centerline.guidance.tracking import LineTracker
from windrow_centerline.guidance.windrow_state import State, WindrowState
from windrow_centerline.settings import DetectorSettings, GuidanceSettings
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.synthetic import RidgeScene

ROWS = np.arange(6)
FORWARD = np.arange(4.5, 10.0, 1.0)


def line(lateral, points=100.0, crest=0.4, forward=FORWARD) -> Centerline:
    lateral = np.broadcast_to(np.asarray(lateral, dtype=np.float64), forward.shape).copy()
    n = forward.size
    return Centerline(rows=(forward - 4.0).astype(np.int64), forward=forward, lateral=lateral, height=np.full(n, 0.4),
                      lateral_raw=lateral, forward_axis='y', forward_raw=forward,
                      point_count=np.full(n, points), crest=np.full(n, crest), ridge_count=np.ones(n, dtype=np.int64),
                      neighbour=np.full(n, np.nan))


def test_row_sigmas_grow_with_stereo_range_few_points_and_a_low_ridge():
    np.testing.assert_allclose(row_sigmas(line(0.0), 0.03, stereo=False), 0.03)
    np.testing.assert_allclose(row_sigmas(line(0.0), 0.03, stereo=True), 0.03 * np.sqrt(np.maximum(1, FORWARD / 5)))
    np.testing.assert_allclose(row_sigmas(line(0.0, points=7.5), 0.03, False), 0.06)  # 30 / 7.5 = 4: twice
    np.testing.assert_allclose(row_sigmas(line(0.0, crest=0.1), 0.03, False), 0.06)  # half the full crest


def test_fusion_is_the_inverse_variance_mean_per_row():
    lidar, stereo = line(0.10), line(0.20, forward=FORWARD[2:])
    fused = fuse([(lidar, np.full(6, 0.03)), (stereo, np.full(4, 0.06))])
    np.testing.assert_array_equal(fused.rows, ROWS)
    expected = np.r_[0.10, 0.10, np.full(4, (0.10 / 0.03**2 + 0.20 / 0.06**2) / (1 / 0.03**2 + 1 / 0.06**2))]
    np.testing.assert_allclose(fused.lateral, expected)
    np.testing.assert_allclose(fused.sigma[2:], 1 / math.sqrt(1 / 0.03**2 + 1 / 0.06**2))
    np.testing.assert_array_equal(fused.sensors, [1, 1, 2, 2, 2, 2])
    assert len(fuse([])) == 0 and len(fuse([(line(0.0, forward=np.empty(0)), np.empty(0))])) == 0


def tracker(**noise) -> LineTracker:
    return LineTracker(noise.get('offset', 0.0), noise.get('heading', 0.0), noise.get('curvature', 0.0))


def test_tracker_carries_the_line_with_the_vehicle_motion():
    track = tracker()
    lateral = 0.2 + 0.05 * FORWARD  # a straight line, 0.05 rad to the right
    track.update(0.0, FORWARD, lateral, np.full(6, 0.001), gate=3.0)
    np.testing.assert_allclose(track.state, [0.2, 0.05, 0.0], atol=2e-3)
    # 2 m further on, the same line is 0.05 * 2 = 0.1 m further right under the vehicle
    state, _ = track.predicted(1.0, speed=2.0, yaw_rate=0.0)
    np.testing.assert_allclose(state[:2], [track.state[0] + 0.1, track.state[1]], atol=1e-5)
    # turning left by 0.1 rad turns the line (x right, y forward) 0.1 rad further right
    state, _ = track.predicted(1.0, speed=0.0, yaw_rate=0.1)
    assert state[1] == pytest.approx(track.state[1] + 0.1)
    rep103 = LineTracker(0, 0, 0, lateral_sign=-1.0)  # y left: the line turns towards -y
    assert rep103.predicted(1.0, 0.0, 0.1)[0][1] == 0.0  # not started: nothing to carry
    rep103.update(0.0, FORWARD, lateral, np.full(6, 0.001), 3.0)
    assert rep103.predicted(1.0, 0.0, 0.1)[0][1] == pytest.approx(rep103.state[1] - 0.1)


def test_tracker_rejects_an_outlier_row_and_trusts_many_frames_over_one():
    track = tracker(offset=0.01)
    for k in range(10):
        track.update(0.1 * k, FORWARD, np.full(6, 0.3), np.full(6, 0.03), gate=3.0)
    pulled = np.full(6, 0.3)
    pulled[3] = 0.9  # a clump of straw 0.6 m off
    used = track.update(1.0, FORWARD, pulled, np.full(6, 0.03), gate=3.0)
    assert used.tolist() == [True, True, True, False, True, True]
    np.testing.assert_allclose(track.lateral_at(FORWARD), 0.3, atol=0.005)


def test_lookahead_errors_and_pure_pursuit_curvature():
    track = tracker()
    track.update(0.0, FORWARD, 0.3 + 0.1 * (FORWARD - 6.0), np.full(6, 1e-4), 3.0)
    g = lookahead(track, 6.0, 0.0)
    assert g.lateral == pytest.approx(0.3, abs=1e-4) and g.forward == 6.0
    assert g.heading == pytest.approx(-math.atan(0.1), abs=1e-4)  # bearing right: clockwise
    assert g.curvature == pytest.approx(2 * -0.3 / (0.3**2 + 36.0), abs=1e-5)  # steer right


def test_windrow_state_hysteresis_by_frames_and_distance():
    settings = GuidanceSettings(confirm_frames=3, lost_distance=1.0, lost_timeout=10.0)
    state = WindrowState(settings)
    odometer = lambda k: 0.28 * k  # noqa: E731 - 10 km/h, 10 frames a second
    assert [state.on_frame(0.1 * k, odometer(k), True, 0.01) for k in range(3)] == [State.LOST, State.LOST, State.DETECTED]
    assert state.on_frame(0.3, odometer(3), True, 0.5) == State.UNCERTAIN  # look-ahead too uncertain
    seen = [state.on_frame(0.1 * k, odometer(k), False, 0.01) for k in range(4, 9)]
    # last seen at 0.84 m; 1.12 m travel later (frame 7) it is lost
    assert seen == [State.UNCERTAIN, State.UNCERTAIN, State.UNCERTAIN, State.LOST, State.LOST]
    assert state.on_frame(1.0, odometer(10), True, 0.01) == State.LOST  # one frame does not bring it back


def ridges(*centres: float, lateral_span=(-6.0, 6.0)) -> np.ndarray:
    """Two or more straight ridges on flat ground as one lattice."""
    scenes = [RidgeScene(offset=c, lateral_span=lateral_span) for c in centres]
    points = scenes[0].lattice(0.05, 0.05)
    for scene in scenes[1:]:
        points[:, 2] = np.maximum(points[:, 2], scene.surface(points[:, 0], points[:, 1]))
    return points.astype(np.float32)


WIDE = DetectorSettings(x_min=-6.0, x_max=6.0)


def test_neighbouring_ridges_the_nearest_to_the_followed_line_is_kept():
    points = ridges(0.2, -3.4)
    found = detect(points, RigidTransform.identity(), WIDE).centerline
    np.testing.assert_allclose(found.lateral_raw, 0.2, atol=0.1)  # the one nearest the vehicle
    np.testing.assert_allclose(found.neighbour, -3.4, atol=0.1)
    np.testing.assert_array_equal(found.ridge_count, 2)
    followed = detect(points, RigidTransform.identity(), WIDE, prior=np.full(13, -3.0)).centerline
    np.testing.assert_allclose(followed.lateral_raw, -3.4, atol=0.1)  # following the other one
    # the paper's single centroid falls between the two: on neither windrow
    paper = detect(points, RigidTransform.identity(), DetectorSettings.paper(x_min=-6.0, x_max=6.0)).centerline
    assert np.all(np.abs(paper.lateral_raw - 0.2) > 1.0) and np.all(np.abs(paper.lateral_raw + 3.4) > 1.0)


def test_stubble_field_gives_no_line_where_the_paper_makes_one_up():
    rng = np.random.default_rng(3)
    stubble = RidgeScene(height=0.0, ground_noise=0.03, cross_slope=0.06).scatter(40_000, rng).astype(np.float32)
    assert len(detect(stubble, RigidTransform.identity(), DetectorSettings()).centerline) == 0
    assert len(detect(stubble, RigidTransform.identity(), DetectorSettings.paper()).centerline) == 6


def test_follower_with_one_sensor_going_quiet():
    settings = GuidanceSettings(stale_after=0.3)
    follower = Follower(['ouster', 'zed'], GridRows.of(DetectorSettings()), settings)
    for k in range(5):
        follower.on_line('ouster', line(0.1), 0.1 * k, 0.1 * k)
        result = follower.on_line('zed', line(0.2), 0.1 * k + 0.05, 0.1 * k + 0.05)
    assert result.fused_sensors == ('ouster', 'zed') and result.state == State.DETECTED
    for k in range(5, 10):  # the ZED stops
        result = follower.on_line('ouster', line(0.1), 0.1 * k, 0.1 * k)
    assert result.fused_sensors == ('ouster',) and 'zed' in follower.stats.stale
    np.testing.assert_allclose(result.fused.lateral, 0.1)
    assert result.state == State.DETECTED and abs(result.guidance.lateral - 0.1) < 0.03
    assert follower.check_inputs(0.95) == State.DETECTED
    assert follower.check_inputs(5.0) == State.LOST  # nothing from anyone: lost, said so
    assert 'no sensor is sending' in follower.windrow.reason


def test_rows_in_shadow_do_not_reach_the_track():
    follower = Follower(['ouster'], GridRows.of(DetectorSettings()), GuidanceSettings())
    for k in range(5):
        follower.on_line('ouster', line(0.1), 0.1 * k, 0.1 * k)
    hidden = line(0.1)
    hidden.lateral_raw[3] = -0.2  # the row 7-8 m ahead: only an edge showed past a nearer part
    result = follower.on_line('ouster', replace(hidden, shadowed=ROWS == 3), 0.5, 0.5)
    np.testing.assert_array_equal(result.fused.rows, [0, 1, 2, 4, 5])
    assert follower.stats.rows_in_shadow == 1 and follower.stats.rows_rejected == 0
    np.testing.assert_allclose(follower.track.tracker.lateral_at(FORWARD), 0.1, atol=1e-3)


@pytest.mark.slow  # a long simulated drive rendered frame by frame
def test_hundred_metres_of_empty_field_never_detected():
    # 100 m at 10 km/h; both sensors at 1.5 Hz: 108 frames of stubble, 1 % cross slope, roughness
    # (each a frame of its own: with no windrow no frame carries over; make drives samples it at the sensors' rates)
    scenario = build('empty', 100.0 / (10 / 3.6), seed=8)
    records = follow(scenario_frames(scenario, {'ouster': 1.5, 'zed': 1.5}, seed=8),
                     DetectorSettings(), GuidanceSettings())
    assert len(records) >= 105
    assert all(r.state == State.LOST for r in records)
    assert all(np.isnan(r.raw) for r in records), 'a frame had a centerline on the empty field'
    assert guidance_summary(records, scenario.drive.speed)['not_lost_without_windrow'] == 0


@pytest.mark.slow  # a long simulated drive rendered frame by frame
@pytest.mark.parametrize('odometry', [False, True])
def test_headland_turn_is_lost_and_detected_guidance_stays_on_the_windrow(odometry):
    # straight on for 2.5 s, then a left turn of 90 degrees in 4 s (radius 7 m at 10 km/h)
    scenario = build('headland', 5.0, seed=9)
    records = follow(scenario_frames(scenario, {'ouster': 6.0, 'zed': 6.0}, seed=9, odometry=odometry),
                     DetectorSettings(), GuidanceSettings())
    summary = guidance_summary(records, scenario.drive.speed)
    assert records[-1].state == State.LOST and summary['lost_after_m'] <= 2.0, summary
    # while it says 'detected' the look-ahead is on the windrow (a quarter of its 1.3-1.8 m width);
    # in the turn it says 'uncertain' when rows stop agreeing with the track, and then 'lost'
    detected = np.array([r.lateral - r.truth for r in records if r.state == State.DETECTED and np.isfinite(r.truth)])
    assert detected.size > 10 and np.max(np.abs(detected)) < 0.3
    assert summary['not_lost_without_windrow'] <= 2  # frames of lost_distance, not more


def test_odometry_is_used_while_fresh_then_the_assumed_speed():
    follower = Follower(['ouster'], GridRows.of(DetectorSettings()), GuidanceSettings(vehicle_speed=2.8))
    assert follower.track.motion(0.0) == (2.8, 0.0)
    follower.track.on_odometry(1.5, 0.2, received=10.0)
    assert follower.track.motion(10.5) == (1.5, 0.2)
    assert follower.track.motion(11.5) == (2.8, 0.0)  # older than a second: not trusted


@functools.cache
def two_windrow_frames() -> tuple:
    """3 s beside a neighbouring windrow 3.5 m left, the Ouster at 10 Hz and the ZED at 15 (rendered once)."""
    return tuple(scenario_frames(build('two-windrows', 3.0, seed=8), {'ouster': 10.0, 'zed': 15.0}, seed=8))


@pytest.mark.slow  # a long simulated drive rendered frame by frame
@pytest.mark.parametrize('jump', [3600.0, -60.0])
def test_a_jump_of_the_stamps_starts_anew_never_on_the_neighbour(jump):
    # A replay's warm-up then its timed run (stamps an hour apart), or a bag looped (a minute
    # back); a wide grid with a neighbouring windrow 3.5 m left. Carried across the jump at the
    # vehicle's speed the track would be kilometres off, and the ridge nearest it the neighbour:
    # instead the windrow is lost at the jump, found again nearest the vehicle, and followed.
    frames = list(two_windrow_frames())
    first = frames[0].stamp
    frames = [f if f.stamp - first < 1.0 else replace(f, stamp=f.stamp + jump) for f in frames]
    records = follow(frames, DetectorSettings(x_min=-6.0, x_max=6.0), GuidanceSettings())
    at_jump = next(k for k, r in enumerate(records) if abs(r.stamp - first) >= 1.0)
    assert records[at_jump - 1].state == State.DETECTED and records[at_jump].state == State.LOST
    # confirm_frames (3) frames later it is detected again, and on the followed windrow throughout
    assert records[at_jump + 2].state == State.DETECTED
    errors = np.array([r.lateral - r.truth for r in records if np.isfinite(r.lateral)])
    assert errors.size > 60 and np.max(np.abs(errors)) < 0.1


def test_the_prior_is_not_carried_across_a_jump_of_the_stamps():
    follower = Follower(['ouster'], GridRows.of(DetectorSettings()), GuidanceSettings(lost_timeout=1.0))
    for k in range(5):
        follower.on_line('ouster', line(0.1), 0.1 * k, 0.1 * k)
    np.testing.assert_allclose(follower.prior(0.5, 0.5), 0.1, atol=0.01)
    assert not follower.jumped(1.4) and follower.jumped(1.41) and follower.jumped(-0.61)
    assert follower.prior(3600.0, 1.0) is None  # carried an hour at 2.8 m/s it would be kilometres off
    changes = follower.windrow.changes
    result = follower.on_line('ouster', line(0.1), 3600.0, 1.0)
    # lost at the jump (one change of state), and this frame the first of confirm_frames again
    assert result.state == State.LOST and follower.windrow.changes == changes + 1
    assert follower.windrow.reason == 'confirming: 1 of 3 frames'
    # the track starts anew from this frame, where the frame puts it
    np.testing.assert_allclose(follower.track.tracker.lateral_at(FORWARD), 0.1, atol=0.01)


def test_a_sensor_whose_clock_runs_off_the_others_has_not_jumped():
    # The ZED stamped a steady 5 s behind the Ouster (its clock not synchronised): its lines are
    # stale (left out of the fusion), but the track is not restarted on each of its frames.
    follower = Follower(['ouster', 'zed'], GridRows.of(DetectorSettings()), GuidanceSettings(stale_after=0.3))
    for k in range(10):
        follower.on_line('ouster', line(0.1), 0.1 * k, 0.1 * k)
        result = follower.on_line('zed', line(0.1), 0.1 * k - 5.0, 0.1 * k + 0.05)
    assert not follower.jumped(0.95 - 5.0, 'zed') and follower.jumped(0.95 - 5.0)
    assert result.state == State.DETECTED and follower.windrow.changes == 1
    assert result.fused_sensors == ('ouster',) and 'behind' in follower.stats.stale['zed']
    assert result.guidance is None  # its frames move neither the track nor the state
    assert follower.on_line('ouster', line(0.1), 1.0, 1.05).guidance.lateral == pytest.approx(0.1, abs=0.01)


@pytest.mark.slow  # a long simulated drive rendered frame by frame
def test_guidance_with_a_stereo_clock_five_seconds_behind_is_the_lidars_alone():
    # The curve with the ZED's stamps 5 s behind (its clock not synchronised): the guidance on
    # the Ouster's frames is what the Ouster alone gives, not lost on every other frame.
    scenario = build('curve', 4.0, seed=7)
    frames = list(scenario_frames(scenario, {'ouster': 10.0, 'zed': 15.0}, seed=7))
    behind = [replace(f, stamp=f.stamp - 5.0) if f.sensor == 'zed' else f for f in frames]

    def ouster_errors(frames: list) -> np.ndarray:
        records = [r for r in follow(frames, DetectorSettings(), GuidanceSettings()) if r.sensor == 'ouster']
        return np.array([r.lateral - r.truth for r in records if np.isfinite(r.truth)])

    alone, with_zed_behind = ouster_errors([f for f in frames if f.sensor == 'ouster']), ouster_errors(behind)
    assert np.isnan(alone).sum() <= 3 and alone.size >= 38  # the first frames, confirming
    np.testing.assert_allclose(with_zed_behind, alone, atol=1e-9)
