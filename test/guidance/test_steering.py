"""The steering law (guidance/steering.py): the trail of rows carried by odometry, the law's
curvature on a line, the limits, and no curvature while there is no guidance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.guidance.follower import Follower, FollowResult
from windrow_centerline.guidance.fusion import fuse
from windrow_centerline.guidance.steering import (
    MAX_APPROACH,
    CurvatureLimits,
    LineAhead,
    Steering,
    WindrowTrail,
    approach_limit,
    unwound_curvature,
    unwound_heading,
    vehicle_curvature,
)
from windrow_centerline.guidance.tracked_line import GridRows
from windrow_centerline.guidance.windrow_state import State
from windrow_centerline.settings import DetectorSettings, GuidanceSettings


def test_the_trail_keeps_rows_where_they_lie_as_the_tractor_drives_onto_them():
    trail = WindrowTrail()
    trail.advance(0.0, 0.0, 0.0)
    forward = np.linspace(4.0, 10.0, 13)
    trail.add(forward, np.full(forward.shape, 0.3), np.full(forward.shape, 0.01), 0.0)
    assert trail.line_at(1.0) is None  # nothing seen within 2 m behind to 3 m beyond 1 m ahead yet
    trail.advance(2.0, 2.5, 0.0)  # 5 m on, straight
    line = trail.line_at(1.0)
    assert line is not None and line.source == 'trail'
    assert line.left == pytest.approx(0.3, abs=1e-9) and line.slope == pytest.approx(0.0, abs=1e-9)
    trail.advance(2.1, 0.0, 1.0)  # turned 0.1 rad left on the spot: the line now runs to the right
    turned = trail.line_at(1.0)
    assert turned is not None and turned.slope == pytest.approx(-math.tan(0.1), abs=1e-6)


def test_the_trail_fits_a_bend_by_its_curvature():
    trail = WindrowTrail()
    trail.advance(0.0, 0.0, 0.0)
    forward = np.linspace(-2.0, 6.0, 33)
    trail.add(forward, 0.5 * 0.02 * forward**2, np.full(forward.shape, 0.01), 0.0)
    line = trail.line_at(1.0)
    assert line is not None
    assert line.curvature == pytest.approx(0.02, rel=1e-6) and line.slope == pytest.approx(0.02, rel=1e-6)


@pytest.mark.parametrize('current', [0.0, 0.01])
def test_on_the_line_the_law_drives_the_line_s_own_curvature(current):
    at = 0.7  # the tractor turning at ``current`` is on a line of that curvature through it
    line = LineAhead(at, 0.5 * current * at * at, current * at, current, 'trail')
    assert vehicle_curvature(line, 2.0, current, 0.2) == pytest.approx(current, abs=1e-6)  # a 1000 km radius


def test_off_the_line_the_law_turns_towards_it():
    left_of = LineAhead(0.7, 0.2, 0.0, 0.0, 'trail')  # the windrow 20 cm to the left
    assert vehicle_curvature(left_of, 2.0, 0.0, 0.2) == pytest.approx(0.2 / 4.0)
    heading_away = LineAhead(0.7, 0.0, -0.05, 0.0, 'trail')  # the tractor turned left of it
    assert vehicle_curvature(heading_away, 2.0, 0.0, 0.2) < 0.0


def test_far_off_the_tractor_closes_in_at_an_angle_that_keeps_the_windrow_in_the_grid():
    narrow = GridRows.of(DetectorSettings())
    wide = GridRows.of(DetectorSettings(x_min=-9.0, x_max=9.0))
    assert approach_limit(narrow) == pytest.approx(math.atan2(2.0, 10.0))
    assert approach_limit(wide) == MAX_APPROACH
    far_left = LineAhead(0.7, 4.4, 0.0, 0.0, 'trail')  # the next windrow asked for, 4.4 m left
    # turned towards it at the limit, the law turns no further; straight at it, it turns away
    at_limit = LineAhead(0.7, 4.4, -math.tan(MAX_APPROACH), 0.0, 'trail')
    assert vehicle_curvature(at_limit, 2.0, 0.0, MAX_APPROACH) == pytest.approx(0.0, abs=1e-9)
    assert vehicle_curvature(far_left, 2.0, 0.0, MAX_APPROACH) == pytest.approx(0.9 * MAX_APPROACH)


def test_far_off_the_turns_are_held_to_what_the_rate_limit_takes_back_in_time():
    rate = 0.15 / 2.78  # [1/m^2]: 0.15 1/m/s at 10 km/h
    across = LineAhead(0.7, 0.0, -math.tan(0.4), 0.0, 'trail')  # turned 0.4 rad across the windrow
    # the linear law's 0.9 x 0.4 = 0.36 1/m could not be taken back before the tractor turned past it
    assert vehicle_curvature(across, 2.0, 0.0, MAX_APPROACH, rate) == pytest.approx(-unwound_curvature(0.4, rate))
    assert unwound_curvature(0.4, rate) < 0.9 * 0.4
    far_left = LineAhead(0.7, 4.4, -math.tan(MAX_APPROACH), 0.0, 'trail')
    assert unwound_heading(4.4, rate) > MAX_APPROACH  # 4.4 m off: the approach angle holds
    assert vehicle_curvature(far_left, 2.0, 0.0, MAX_APPROACH, rate) == pytest.approx(0.0, abs=1e-9)
    # at 15 km/h, 1.5 m off: a heading it can unwind in time, below the linear law's offset / 3.6 m
    fast = 0.15 / (15 / 3.6)
    near_left = LineAhead(0.7, 1.5, 0.0, 0.0, 'trail')
    assert unwound_heading(1.5, fast) < min(MAX_APPROACH, 1.5 / 3.6)
    assert vehicle_curvature(near_left, 2.0, 0.0, MAX_APPROACH, fast) == pytest.approx(
        min(0.9 * unwound_heading(1.5, fast), unwound_curvature(unwound_heading(1.5, fast), fast)))


def _turned_across(bounded: bool, seconds: float = 20.0) -> np.ndarray:
    """The offsets [m] of a tractor at 10 km/h, turned 25 deg across a straight windrow on it,
    steered by the law at 20 Hz within 0.2 1/m and 0.15 1/m/s through a 0.25 s steering lag."""
    speed, dt, lag = 10 / 3.6, 0.05, 0.25
    offset, heading, driven = 0.0, math.radians(25.0), 0.0
    limits = CurvatureLimits(maximum=0.2, rate=0.15)
    offsets = []
    for step in range(int(seconds / dt)):
        at = speed * lag
        line = LineAhead(at, -(offset + at * math.sin(heading)) / math.cos(heading), -math.tan(heading), 0.0, 'trail')
        wanted = vehicle_curvature(line, 2.0, driven, MAX_APPROACH, 0.15 / speed if bounded else math.inf)
        command = limits.limited(wanted, step * dt)
        limits.commanded(command, step * dt)
        driven += (command - driven) * (1.0 - math.exp(-dt / lag))
        heading += speed * driven * dt
        offset += speed * math.sin(heading) * dt
        offsets.append(offset)
    return np.array(offsets)


def test_turned_across_the_windrow_the_tractor_crosses_it_once_and_settles():
    def crossings(offsets: np.ndarray) -> int:
        return int(np.count_nonzero(np.diff(np.sign(offsets[np.abs(offsets) > 0.03]))))

    offsets = _turned_across(bounded=True)
    assert crossings(offsets) == 0  # out across it (as far as the rate limit turns it), then back, not past it
    assert np.abs(offsets[-200:]).max() < 0.01  # the last 10 s on it
    # the linear law alone, its turns lagging behind the rate limit, swings across it and back
    assert crossings(_turned_across(bounded=False)) >= 4


def test_the_limits_keep_the_maximum_and_the_rate():
    limits = CurvatureLimits(maximum=0.2, rate=0.1)
    assert limits.limited(0.5, 0.0) == 0.2  # the first command: only the maximum
    limits.commanded(0.0, 0.0)
    assert limits.limited(0.5, 0.5) == pytest.approx(0.05)  # 0.1 /m/s for 0.5 s
    assert limits.limited(-0.5, 0.5) == pytest.approx(-0.05)
    assert limits.limited(0.5, -1.0) == 0.0  # a stamp before the last: no change
    limits.reset()
    assert limits.limited(0.1, 9.0) == pytest.approx(0.1)


def _line(lateral: float, rows: GridRows) -> Centerline:
    forward = rows.centres
    return Centerline(rows=np.arange(forward.size), forward=forward, lateral=np.full(forward.size, lateral), height=np.zeros(forward.size),
                      lateral_raw=np.full(forward.size, lateral), forward_axis='y', sigma=np.full(forward.size, 0.01))


def test_no_curvature_while_lost_or_switching_and_the_trail_starts_anew():
    settings = GuidanceSettings()
    rows = GridRows.of(DetectorSettings())
    follower = Follower(('lidar',), rows, settings)
    steering = Steering(settings, rows)
    command = None
    for k in range(20):
        result = follower.on_line('lidar', _line(0.1, rows), 0.05 * k, 0.05 * k)
        command = steering.on_frame(result, follower.track.tracker, 0.05 * k, 2.78, 0.0, odometry=False)
    assert command is not None and command.source in ('trail', 'tracked')
    assert steering.trail.points.size
    for state in (State.LOST, State.SWITCHING):
        none = FollowResult(fuse([]), (), state, None)
        assert steering.on_frame(none, follower.track.tracker, 1.1, 2.78, 0.0, odometry=False) is None
        assert not steering.trail.points.size
