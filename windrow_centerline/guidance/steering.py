"""The steering law: from the tracked windrow to the curvature the tractor is to drive (no rclpy).

Two laws (``steering_law``):

- ``vehicle`` (the default) steers the tractor itself onto the windrow. The rows seen 4-10 m
  ahead are kept in the odometry frame (``WindrowTrail``) until the tractor drives over them, so
  the windrow under it and just ahead is what was seen, not the tracked curve extrapolated back
  from 4 m. At ``steering_lag`` of travel ahead (where the actuator will have answered) the law
  takes that line's own curvature (feed-forward) and adds feedback on the tractor's offset and
  heading from it, a second-order response over ``steering_distance`` of travel. Without fresh
  odometry the rows cannot be carried, and the tracked line (its offset, heading and curvature
  fitted 4-10 m ahead) is read at the same point instead.
- ``pure_pursuit`` is the arc through the look-ahead target (``Guidance.curvature``): it cuts
  the S-curves' corners by the look-ahead, as the comparison in docs/guidance.md shows.

Far from the line (a switch, the end of a headland turn) the law also asks only for turns the
curvature rate limit can take back in time (``unwound_heading``, ``unwound_curvature``). The
command then keeps to ``max_curvature`` and changes by at most ``max_curvature_rate`` per second
of stamps (``CurvatureLimits``).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from windrow_centerline.choices import SteeringLaw
from windrow_centerline.guidance.follower import FollowResult
from windrow_centerline.guidance.tracked_line import GridRows
from windrow_centerline.guidance.tracking import LineTracker
from windrow_centerline.guidance.windrow_state import NO_GUIDANCE
from windrow_centerline.settings import GuidanceSettings

# The trail keeps what it saw this long [s] and this far behind the tractor [m].
TRAIL_SECONDS = 6.0
TRAIL_BEHIND = 3.0
# The trail's line at the preview point is fitted to the rows within these of it [m] ...
FIT_BEHIND, FIT_AHEAD = 2.0, 3.0
# ... and only with this many rows spanning this much of the road [m]; else the tracked line.
FIT_MIN_ROWS, FIT_MIN_SPAN = 8, 2.0
# The feedback's damping: a little under critical, so the tractor settles without creeping.
DAMPING = 0.9
# Far off the windrow (a switch to the next, turned across it) the tractor closes in on it at an
# angle that keeps the windrow in the grid to its far edge (approach_limit), and never above this [rad].
MAX_APPROACH = 0.5
# Far from the line, turns are planned to be taken back at this share of the curvature rate limit,
# and headings within this share of the offset (the rest: the actuator's lag, the line's noise).
TURN_SHARE, OFFSET_SHARE = 0.7, 0.5


@dataclass(frozen=True)
class LineAhead:
    """The windrow at a point ``at`` [m] ahead of the tractor, in the tractor's terms: how far left
    of its forward axis it lies [m], its slope there (d left / d forward) and its curvature [1/m]."""

    at: float
    left: float
    slope: float
    curvature: float
    source: str  # 'trail' (the rows driven onto) or 'tracked' (the tracked line)


class WindrowTrail:
    """The windrow's rows as seen, kept in the odometry frame while the tractor drives onto them.

    ``advance`` moves the tractor by odometry (forward speed, yaw rate) to a stamp; ``add`` keeps
    a frame's rows (forward, left of the tractor, sigma); ``line_at`` fits the rows around a point
    ahead, in the tractor's current terms."""

    def __init__(self) -> None:
        self.pose = np.zeros(3)  # x, y [m], yaw [rad] of the tractor in the trail's frame
        self.stamp: float | None = None
        self.points = np.empty((0, 4))  # x, y, sigma, stamp

    def clear(self) -> None:
        self.pose, self.stamp, self.points = np.zeros(3), None, np.empty((0, 4))

    def advance(self, stamp: float, speed: float, yaw_rate: float) -> None:
        """The tractor moved on to ``stamp`` (a stamp before the last moves nothing)."""
        if self.stamp is not None and stamp > self.stamp:
            dt = stamp - self.stamp
            x, y, yaw = self.pose
            middle = yaw + 0.5 * yaw_rate * dt  # the mid-point heading: exact for an arc to second order
            self.pose = np.array([x + speed * dt * math.cos(middle), y + speed * dt * math.sin(middle),
                                  yaw + yaw_rate * dt])
        self.stamp = stamp if self.stamp is None else max(self.stamp, stamp)

    def add(self, forward: np.ndarray, left: np.ndarray, sigma: np.ndarray, stamp: float) -> None:
        x, y, yaw = self.pose
        cos, sin = math.cos(yaw), math.sin(yaw)
        forward, left = np.asarray(forward, dtype=np.float64), np.asarray(left, dtype=np.float64)
        new = np.column_stack([x + forward * cos - left * sin, y + forward * sin + left * cos,
                               np.asarray(sigma, dtype=np.float64), np.full(forward.shape, stamp)])
        kept = self.points[self.points[:, 3] >= stamp - TRAIL_SECONDS]
        forward_now, _ = self._in_tractor_terms(kept)
        self.points = np.concatenate([kept[forward_now >= -TRAIL_BEHIND], new])

    def _in_tractor_terms(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x, y, yaw = self.pose
        dx, dy = points[:, 0] - x, points[:, 1] - y
        cos, sin = math.cos(yaw), math.sin(yaw)
        return dx * cos + dy * sin, -dx * sin + dy * cos

    def line_at(self, at: float) -> LineAhead | None:
        """The rows within FIT_BEHIND / FIT_AHEAD of ``at`` fitted by a parabola (weighed by their
        sigma); None with too few rows or too short a stretch of them."""
        forward, left = self._in_tractor_terms(self.points)
        near = (forward >= at - FIT_BEHIND) & (forward <= at + FIT_AHEAD)
        if np.count_nonzero(near) < FIT_MIN_ROWS:
            return None
        along = forward[near] - at
        if along.max() - along.min() < FIT_MIN_SPAN:
            return None
        weight = 1.0 / self.points[near, 2]
        design = np.column_stack([np.ones_like(along), along, 0.5 * along * along]) * weight[:, None]
        (offset, slope, curvature), *_ = np.linalg.lstsq(design, left[near] * weight, rcond=None)
        return LineAhead(at, float(offset), float(slope), float(curvature), 'trail')


def tracked_line_at(tracker: LineTracker, at: float) -> LineAhead:
    """The tracked line (fitted to the rows 4-10 m ahead) read at ``at``, in the tractor's terms."""
    sign = -tracker.lateral_sign  # lateral -> left
    offset, heading, curvature = tracker.state
    return LineAhead(at, sign * float(offset + heading * at + 0.5 * curvature * at * at),
                     sign * float(heading + curvature * at), sign * float(curvature), 'tracked')


def approach_limit(rows: GridRows) -> float:
    """The steepest angle [rad] to close in on the windrow at: one at which the windrow seen at the
    grid's far edge stays within its nearer side (0.2 rad on the 4 m grid, MAX_APPROACH on a wide one)."""
    half_width = min(-rows.lateral_span[0], rows.lateral_span[1])
    return min(MAX_APPROACH, math.atan2(max(half_width, 0.0), rows.forward_max))


def vehicle_curvature(line: LineAhead, settle_distance: float, current: float, max_approach: float,
                      rate_per_metre: float = math.inf) -> float:
    """The curvature that brings the tractor onto ``line`` [1/m]: the line's own, plus feedback on
    the offset and heading the tractor (driving on at ``current`` curvature until ``line.at``)
    would have from it. Linearised, offset'' + 2 z/d offset' + offset/d^2 = 0 over the distance
    driven: settled in about 5 ``settle_distance`` (d) whatever the speed. Written as a heading
    to hold towards the line (offset / 2 z d, at most ``max_approach``) and the turn to it.

    Far from the line both are also held to what the steering can take back in time, with the
    curvature changing by at most ``rate_per_metre`` [1/m^2] of travel: a heading the tractor can
    unwind within its offset, a turn it can unwind within its heading error. Otherwise the
    rate-limited turns lag the feedback and it overshoots, again and again (a limit cycle)."""
    offset = line.left - 0.5 * current * line.at * line.at
    heading = math.atan(line.slope) - current * line.at
    curvature = line.curvature / (1.0 + line.slope * line.slope) ** 1.5
    approach = min(max_approach, abs(offset) / (2.0 * DAMPING * settle_distance),
                   unwound_heading(abs(offset), rate_per_metre))
    turn_to = heading + math.copysign(approach, offset)
    turn = min(2.0 * DAMPING * abs(turn_to) / settle_distance, unwound_curvature(abs(turn_to), rate_per_metre))
    return curvature + math.copysign(turn, turn_to)


def unwound_heading(offset: float, rate_per_metre: float) -> float:
    """The heading [rad] from which the turn back (unwound_curvature) comes straight within
    OFFSET_SHARE of ``offset`` [m]: turning at sqrt(2 r h), h takes 2/3 h^1.5 / sqrt(2 r) across."""
    if math.isinf(rate_per_metre):
        return math.inf
    rate = TURN_SHARE * rate_per_metre
    return (1.5 * math.sqrt(2.0 * rate) * OFFSET_SHARE * offset) ** (2.0 / 3.0)


def unwound_curvature(heading: float, rate_per_metre: float) -> float:
    """The curvature [1/m] from which, ramped back to the line's at TURN_SHARE of ``rate_per_metre``
    [1/m^2], the tractor turns through ``heading`` [rad] on the way: sqrt(2 r h)."""
    if math.isinf(rate_per_metre):
        return math.inf
    return math.sqrt(2.0 * TURN_SHARE * rate_per_metre * heading)


@dataclass
class CurvatureLimits:
    """|curvature| <= ``maximum`` [1/m]; a change of at most ``rate`` [1/m/s] per second of stamps
    from the last command (none yet: from straight ahead)."""

    maximum: float
    rate: float
    last: float = 0.0
    stamp: float | None = None

    def limited(self, curvature: float, stamp: float) -> float:
        if self.stamp is not None:
            step = self.rate * max(stamp - self.stamp, 0.0)
            curvature = min(max(curvature, self.last - step), self.last + step)
        return max(-self.maximum, min(self.maximum, curvature))

    def commanded(self, curvature: float, stamp: float) -> None:
        self.last, self.stamp = curvature, stamp

    def reset(self) -> None:
        self.last, self.stamp = 0.0, None


@dataclass(frozen=True)
class SteeringCommand:
    """What the law asks of the tractor after one cloud: ``curvature`` within the limits [1/m],
    ``speed`` the forward speed it was computed for [m/s], and where its line came from."""

    stamp: float
    curvature: float
    speed: float
    source: str  # 'trail', 'tracked' or 'pure_pursuit'


class Steering:
    """The steering law over the follower's frames. ``on_frame`` after each cloud's update: the
    fused rows join the trail (moved on by the motion the follower predicted with), and the law
    gives the curvature (None while the windrow is lost or being switched to, the trail cleared)."""

    def __init__(self, settings: GuidanceSettings, rows: GridRows) -> None:
        self.settings = settings
        self.max_approach = approach_limit(rows)
        self.trail = WindrowTrail()
        self.limits = CurvatureLimits(settings.max_curvature, settings.max_curvature_rate)
        self.driven, self.driven_stamp = 0.0, -math.inf  # without odometry: the curvature driven, as commanded

    def configure(self, settings: GuidanceSettings, rows: GridRows) -> None:
        self.settings, self.max_approach = settings, approach_limit(rows)
        self.limits.maximum, self.limits.rate = settings.max_curvature, settings.max_curvature_rate

    def reset(self) -> None:
        """Anew (engaged, the clock jumped): no trail, the tractor taken to drive straight."""
        self.trail.clear()
        self.limits.reset()
        self.driven, self.driven_stamp = 0.0, -math.inf

    def on_frame(self, follow: FollowResult, tracker: LineTracker, stamp: float, speed: float, yaw_rate: float,
                 odometry: bool) -> SteeringCommand | None:
        """One frame's result ``follow`` and the tracked line ``tracker`` after it, with the motion
        the follower predicted by (forward speed [m/s], yaw rate [rad/s]; ``odometry``: measured,
        else the tractor is taken to turn as it was commanded). None: no guidance this frame."""
        s = self.settings
        if follow.state in NO_GUIDANCE:
            self.trail.clear()  # the windrow left behind, or one not yet confirmed: nothing to steer onto
            return None
        if not odometry:
            # no odometry: the tractor is taken to turn as it was commanded, through the actuator's lag
            yaw_rate = speed * self._driven(stamp)
        self.trail.advance(stamp, speed, yaw_rate)
        if follow.guidance is None:  # a frame stamped behind the others (stale): it moves nothing
            return None
        fused = follow.fused
        if len(fused):
            self.trail.add(fused.forward_raw, -tracker.lateral_sign * fused.lateral_raw, fused.sigma, stamp)
        if s.steering_law == SteeringLaw.PURE_PURSUIT:
            wanted, source = follow.guidance.curvature, 'pure_pursuit'
        else:
            at = speed * s.steering_lag
            line = self.trail.line_at(at) or tracked_line_at(tracker, at)
            # the curvature driven now: odometry's, else the last command's
            current = yaw_rate / speed if speed > s.min_steering_speed else self.limits.last
            rate_per_metre = s.max_curvature_rate / max(speed, s.min_steering_speed)
            wanted = vehicle_curvature(line, s.steering_distance, current, self.max_approach, rate_per_metre)
            source = line.source
        return SteeringCommand(stamp, self.limits.limited(wanted, stamp), speed, source)

    def _driven(self, stamp: float) -> float:
        """The curvature the tractor drives at ``stamp`` as the last commands would have it turn:
        each followed through a first-order lag of steering_lag."""
        last, since = self.limits.last, self.limits.stamp
        if since is None:
            return self.driven
        lag = self.settings.steering_lag
        share = 1.0 - math.exp(-max(stamp - self.driven_stamp, 0.0) / lag) if lag > 0 else 1.0
        self.driven += (last - self.driven) * share
        self.driven_stamp = max(self.driven_stamp, stamp)
        return self.driven

    def commanded(self, command: SteeringCommand) -> None:
        """``command`` was sent: the next is limited from it."""
        self.limits.commanded(command.curvature, command.stamp)
