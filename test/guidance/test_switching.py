"""Switching windrows in the follower: a switch to a neighbour on request (and one refused where
there is none), confirmed before guidance resumes, with one sensor or two; while lost, the windrow
``follow`` names. The same driven in closed loop on a simulated field: the drive matrix
(test/evaluation/test_drive_matrix.py)."""

from __future__ import annotations

import numpy as np
import pytest

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.guidance.follower import Follower
from windrow_centerline.guidance.tracked_line import GridRows
from windrow_centerline.guidance.windrow_state import NO_GUIDANCE, State
from windrow_centerline.settings import DetectorSettings, GuidanceSettings

SEED = 0  # windrows at 0, -4.9 and -11.4 m; after the turn the second lies 2.3 m left, the third 4.2 m right
FORWARD = np.arange(4.5, 10.0, 1.0)
LIDAR = ('ouster',)


def two_ridges(followed: float, other: float | None) -> Centerline:
    """A line on the ridge at ``followed`` with a neighbour at ``other`` (None: none) in every row."""
    n = FORWARD.size
    lateral = np.full(n, followed)
    sides = np.full((n, 2), np.nan)
    if other is not None:
        sides[:, 0 if other < followed else 1] = other
    return Centerline(rows=np.arange(n), forward=FORWARD, lateral=lateral, height=np.full(n, 0.4),
                      lateral_raw=lateral, forward_axis='y', forward_raw=FORWARD, point_count=np.full(n, 100.0),
                      crest=np.full(n, 0.4), ridge_count=np.ones(n, dtype=np.int64),
                      neighbour=np.full(n, np.nan if other is None else other), neighbours=sides)


def test_a_switch_shifts_the_track_and_is_confirmed_before_guidance_resumes():
    # Vario base_link: x is right, so the neighbour at x = -5 is on the left
    follower = Follower(['ouster'], GridRows.of(DetectorSettings(x_min=-9.0, x_max=9.0)), GuidanceSettings(confirm_frames=3))
    for k in range(4):
        result = follower.on_line('ouster', two_ridges(0.0, -5.0), 0.1 * k, 0.1 * k)
    assert result.state == State.DETECTED
    accepted, text = follower.select('right')
    assert not accepted and 'no windrow seen on the right' in text and follower.windrow.state == State.DETECTED
    accepted, text = follower.select('left')
    assert accepted and 'switching by -5.00 m' in text and follower.windrow.state == State.SWITCHING
    prior = follower.prior(0.4, 0.4)
    np.testing.assert_allclose(prior, -5.0, atol=0.05)  # the detector now keeps the neighbour
    states = []
    for k in range(4, 7):
        result = follower.on_line('ouster', two_ridges(-5.0, 0.0), 0.1 * k, 0.1 * k)
        states.append(result.state)
        assert (result.guidance is None) == (result.state == State.SWITCHING)
    assert states == [State.SWITCHING, State.SWITCHING, State.DETECTED]
    assert result.guidance.lateral == pytest.approx(-5.0, abs=0.05)
    assert follower.select('sideways')[0] is False


def test_two_sensors_that_place_the_neighbour_apart_confirm_a_switch_within_a_second():
    # the Ouster puts the neighbour at -4.24 m, the ZED at -4.00 (a stereo camera's far side, 4 m
    # out, centimetres off): the shift lies between them, and the new windrow's rows must still pass
    # the gate; the ZED's, further off the track than its noise, are gated out, and that must not
    # break the confirmation. The two sensors at their own rates and stamps.
    follower = Follower(['ouster', 'zed'], GridRows.of(DetectorSettings(x_min=-6.0, x_max=6.0)), GuidanceSettings())
    clock = {'ouster': 1 / 18.3, 'zed': 1 / 23.5}
    frames = sorted((k * period, sensor) for sensor, period in clock.items() for k in range(60))
    place = {'ouster': -4.24, 'zed': -4.00}
    switched_at, confirmed_at = None, None
    for stamp, sensor in frames:
        if switched_at is None and stamp >= 1.0:
            accepted, text = follower.select('left')
            assert accepted and 'switching by -4.12' in text, text
            switched_at = stamp
        on = (place[sensor], 0.0) if switched_at is not None else (0.0, place[sensor])
        result = follower.on_line(sensor, two_ridges(*on), stamp, stamp)
        if switched_at is not None and confirmed_at is None and result.state == State.DETECTED:
            confirmed_at = stamp
        assert (result.guidance is None) == (result.state in NO_GUIDANCE)
    assert confirmed_at is not None and confirmed_at - switched_at <= 1.0, follower.windrow.reason
    assert result.guidance.lateral == pytest.approx(-4.24, abs=0.1)


def test_while_lost_follow_takes_the_windrow_on_its_side():
    # lost, the detector finds the ridge nearest the axis: 2 m right, a neighbour 3 m left; with
    # follow left that one is not taken, the next clouds look for the one beside it
    follower = Follower(['ouster'], GridRows.of(DetectorSettings(x_min=-9.0, x_max=9.0)), GuidanceSettings(follow='left'))
    result = follower.on_line('ouster', two_ridges(2.0, -3.0), 0.0, 0.0)
    assert result.state == State.LOST and 'looking for the one beside it' in follower.stats.selection
    np.testing.assert_allclose(follower.prior(0.1, 0.1), -3.0)
    for k in range(1, 4):
        result = follower.on_line('ouster', two_ridges(-3.0, 2.0), 0.1 * k, 0.1 * k)
    assert result.state == State.DETECTED and result.guidance.lateral == pytest.approx(-3.0, abs=0.05)
    # a windrow ahead (within a metre of the axis) is taken whichever side is asked for
    ahead = Follower(['ouster'], GridRows.of(DetectorSettings()), GuidanceSettings(follow='right', confirm_frames=1))
    assert ahead.on_line('ouster', two_ridges(-0.6, -5.0), 0.0, 0.0).state == State.DETECTED
