"""From per-sensor centerlines to what a steering controller follows (no rclpy).

The Follower keeps each sensor's latest line, fuses the fresh ones row by row, feeds
every frame's rows to the LineTracker, decides the windrow state (detected /
uncertain / lost, with hysteresis; switching while it moves to a neighbouring windrow) and
reads the guidance off the tracked line at the look-ahead distance. ``follow`` says which
windrow is taken when one is found, and select() moves to a neighbour. Signs: ``lateral`` is the target's coordinate on the target
frame's lateral axis (Vario base_link x: right; REP-103 y: left); ``heading`` and
``curvature`` are counter-clockwise positive (REP-103 yaw), so a positive curvature
steers left.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.noise import row_sigmas
from windrow_centerline.guidance.fusion import FusedLine, fuse
from windrow_centerline.guidance.tracking import LineTracker
from windrow_centerline.params import SPECS
from windrow_centerline.settings import DetectorSettings, GuidanceSettings

if TYPE_CHECKING:  # steering.py builds on this module
    from windrow_centerline.guidance.steering import SteeringCommand

DETECTED, UNCERTAIN, LOST, SWITCHING = 'detected', 'uncertain', 'lost', 'switching'
STATES = (DETECTED, UNCERTAIN, LOST, SWITCHING)
NO_GUIDANCE = (LOST, SWITCHING)  # the states in which no look-ahead target is given
NEAREST, LEFT, RIGHT = 'nearest', 'left', 'right'
SIDES = SPECS['follow'].choices  # the follow parameter's: these three
# A windrow whose centre lies within this [m] of the vehicle's forward axis is ahead: it counts as
# on either side (windrows are 1-2 m wide and lie 4-8 m apart).
AHEAD = 1.0
# Frames stamped further than lost_timeout, and at least this [s], from the last one (either way)
# start anew: see Follower.jumped.
MIN_STAMP_JUMP = 0.5


@dataclass(frozen=True)
class GridRows:
    """What the follower needs of the detector's grid: where its rows lie along the forward axis."""

    forward_axis: str  # 'x' or 'y' of the target frame
    centres: np.ndarray  # [m] forward position of each row's centre, near to far
    lateral_span: tuple[float, float] = (-2.0, 2.0)  # [m] the grid's lateral extent
    forward_max: float = 10.0  # [m] its far edge

    @classmethod
    def of(cls, settings: DetectorSettings) -> GridRows:
        return cls(settings.forward_axis, settings.row_centres, (settings.lateral_min, settings.lateral_max),
                   settings.forward_max)


@dataclass(frozen=True)
class Guidance:
    """The look-ahead target on the tracked line and the errors a controller steers by."""

    stamp: float
    lateral: float  # [m] on the target frame's lateral axis
    forward: float  # [m], the look-ahead distance
    heading: float  # [rad] of the windrow at the target, relative to forward, CCW positive
    curvature: float  # [1/m] pure pursuit: 2 * left offset / distance^2, CCW positive
    lateral_sigma: float  # [m] standard deviation of ``lateral``


def lookahead(tracker: LineTracker, distance: float, stamp: float) -> Guidance:
    lateral = float(tracker.lateral_at(np.array([distance]))[0])
    sign = tracker.lateral_sign
    left = -sign * lateral  # how far left of the vehicle's forward axis the target lies
    heading = -sign * math.atan(tracker.slope_at(distance))
    curvature = 2.0 * left / (left * left + distance * distance)
    return Guidance(stamp, lateral, distance, heading, curvature, tracker.lateral_sigma_at(distance))


class WindrowState:
    """detected / uncertain / lost with hysteresis.

    lost -> detected after ``confirm_frames`` frames in a row see the windrow; detected ->
    uncertain on a frame that does not (or when the look-ahead is too uncertain); uncertain
    -> lost after ``lost_distance`` of travel or ``lost_timeout`` without seeing it. switching
    (moving to a neighbouring windrow) is confirmed as lost is, and lost as uncertain is.
    """

    def __init__(self, settings: GuidanceSettings) -> None:
        self.settings = settings
        self.state = LOST
        self.streak = 0
        self.last_seen: tuple[float, float] | None = None  # (stamp, odometer)
        self.changes = 0
        self.reason = 'no windrow seen yet'

    def _set(self, state: str, reason: str) -> None:
        if state != self.state:
            self.changes += 1
        self.state, self.reason = state, reason

    def on_frame(self, stamp: float, odometer: float, seen: bool, lateral_sigma: float,
                 seen_by_another: bool = False) -> str:
        """One sensor's frame: ``seen`` whether its rows saw the windrow, ``seen_by_another``
        whether another fresh sensor's latest line did. While confirming (lost or switching), a
        frame that misses what another sensor still sees changes nothing: one sensor's rows gated
        out (two sensors placing a neighbour centimetres apart) must not restart the count."""
        s = self.settings
        if not seen and seen_by_another and self.state in (LOST, SWITCHING):
            return self.state
        if seen:
            self.streak += 1
            self.last_seen = (stamp, odometer)
            if self.state in (LOST, SWITCHING) and self.streak < s.confirm_frames:
                self.reason = f'confirming: {self.streak} of {s.confirm_frames} frames'
            elif lateral_sigma > s.uncertain_sigma:
                self._set(UNCERTAIN, f'look-ahead uncertain: +-{lateral_sigma:.3f} m')
            else:
                self._set(DETECTED, 'windrow in view')
            return self.state
        self.streak = 0
        if self.state == LOST:
            self.reason = 'no windrow in view'
            return self.state
        since_stamp, since_odometer = self.last_seen if self.last_seen else (stamp, odometer)
        travelled, waited = odometer - since_odometer, stamp - since_stamp
        if travelled >= s.lost_distance or waited >= s.lost_timeout:
            self._set(LOST, f'not seen for {travelled:.2f} m / {waited:.2f} s')
        elif self.state != SWITCHING:
            self._set(UNCERTAIN, f'not seen for {travelled:.2f} m')
        return self.state

    def on_switch(self, reason: str, stamp: float, odometer: float) -> None:
        """A move to a neighbouring windrow began: no guidance until confirm_frames frames see it."""
        self.streak = 0
        self.last_seen = (stamp, odometer)
        self._set(SWITCHING, reason)

    def on_silence(self, reason: str) -> None:
        self.streak = 0
        self._set(LOST, reason)


@dataclass
class SensorLine:
    line: Centerline
    sigma: np.ndarray
    stamp: float
    received: float


@dataclass(frozen=True)
class FollowResult:
    """What one frame produced."""

    fused: FusedLine
    fused_sensors: tuple[str, ...]
    state: str
    guidance: Guidance | None  # None while lost
    steering: SteeringCommand | None = None  # the steering law's curvature, set by the pipeline


@dataclass
class FollowerStats:
    frames: int = 0
    rows_used: int = 0
    rows_rejected: int = 0
    rows_in_shadow: int = 0  # rows left out because a nearer part of the windrow hid them (detector.shadowed_rows)
    neighbour_rows: int = 0  # rows of the latest frames that held another ridge
    neighbour_lateral: float = math.nan  # median lateral of the nearest other ridge, latest frame
    selection: str = ''  # what the last switch request (select) did, or the side rule did
    stale: dict[str, str] = field(default_factory=dict)


class Follower:
    """The per-frame guidance pipeline for a set of sensors; feed it centerlines in arrival order."""

    def __init__(self, sensors: Sequence[str], rows: GridRows, settings: GuidanceSettings) -> None:
        self.sensors = list(sensors)
        self.latest: dict[str, SensorLine] = {}
        self.odometry: tuple[float, float, float] | None = None  # (speed, yaw rate, received)
        self.odometer = 0.0
        self.stamp: float | None = None  # the newest stamp of any sensor
        self.stats = FollowerStats()
        self.rows = rows
        self.settings = settings
        self.tracker = self._new_tracker()
        self.windrow = WindrowState(settings)
        self.latest_received = 0.0  # the receive time of the newest line
        self.wanted: float | None = None  # while lost: the lateral of the windrow ``follow`` asks for

    def _new_tracker(self) -> LineTracker:
        s = self.settings
        sign = 1.0 if self.rows.forward_axis == 'y' else -1.0
        return LineTracker(s.track_offset_noise, s.track_heading_noise, s.track_curvature_noise, sign)

    def configure(self, rows: GridRows, settings: GuidanceSettings) -> None:
        """New settings; a changed grid or frame restarts the track."""
        restart = rows.forward_axis != self.rows.forward_axis
        self.rows, self.settings = rows, settings
        self.windrow.settings = settings
        state, covariance, stamp = self.tracker.state, self.tracker.covariance, self.tracker.stamp
        self.tracker = self._new_tracker()
        if not restart:
            self.tracker.state, self.tracker.covariance, self.tracker.stamp = state, covariance, stamp
        else:
            self.windrow.on_silence('settings changed')
            self.latest.clear()

    def restart(self, reason: str) -> None:
        """Lost, and the stamps of another time forgotten: the track, the latest lines (stamped
        ahead, they would make every new one stale), the newest stamp."""
        self.windrow.on_silence(reason)
        self.tracker.reset()
        self.latest.clear()
        self.stamp = None

    def on_odometry(self, speed: float, yaw_rate: float, received: float) -> None:
        self.odometry = (speed, yaw_rate, received)

    def odometry_fresh(self, now: float) -> bool:
        return self.odometry is not None and now - self.odometry[2] <= self.settings.odometry_timeout

    def motion(self, received: float) -> tuple[float, float]:
        """(forward speed, yaw rate) to predict with: fresh odometry, else the assumed speed."""
        odometry = self.odometry
        if odometry is not None and self.odometry_fresh(received):
            return odometry[0], odometry[1]
        return self.settings.vehicle_speed, 0.0

    def jumped(self, stamp: float, sensor: str | None = None) -> bool:
        """Whether ``stamp`` lies further than lost_timeout (and MIN_STAMP_JUMP) from the newest
        stamp, forward or back, and (given ``sensor``) from that sensor's own last one: a replay
        started again or looped, a recording resumed, a clock set. Nothing was seen in between;
        carried across the gap at the vehicle's speed the line would be kilometres off, and the
        ridge nearest it could be a neighbouring windrow. (A sensor whose clock runs steadily
        off the others' has not jumped: its lines are left out as stale, see fresh_sensors.)"""
        limit = max(self.settings.lost_timeout, MIN_STAMP_JUMP)
        if self.stamp is None or abs(stamp - self.stamp) <= limit:
            return False
        if sensor is None:
            return True
        own = self.latest.get(sensor)  # its last line (none yet, or none since a jump: no own jump)
        return own is not None and abs(stamp - own.stamp) > limit

    def prior(self, stamp: float, received: float, sensor: str | None = None) -> np.ndarray | None:
        """The followed line's lateral position at each grid row centre at ``stamp``, for the
        detector to keep the right ridge of ``sensor``'s cloud; None while no track or across a
        jump of the stamps."""
        if self.jumped(stamp, sensor):
            return None
        if not self.tracker.started:
            # lost, ``follow`` may have asked for the windrow beside the one found (see _on_wanted_side)
            return None if self.wanted is None else np.full(self.rows.centres.shape, self.wanted)
        if self.windrow.state == LOST and self.wanted is None:
            return None
        state, _ = self.tracker.predicted(stamp, *self.motion(received))
        return self.tracker.lateral_at(self.rows.centres, state)

    def _left_of(self, lateral: np.ndarray) -> np.ndarray:
        """How far left of the vehicle's forward axis ``lateral`` lies."""
        return -self.tracker.lateral_sign * np.asarray(lateral, dtype=np.float64)

    def _side_column(self, side: str) -> int:
        """The column of Centerline.neighbours that lies on ``side`` (left or right): 0 holds the
        lower lateral, which is left where the lateral axis points right (Vario x)."""
        return 0 if (side == LEFT) == (self.tracker.lateral_sign > 0) else 1

    def _neighbour_offsets(self, side: str) -> np.ndarray:
        """Per row of the fresh sensors' latest lines: how far [m, lateral] the next ridge on
        ``side`` lies from the followed one (rows without one left out)."""
        column = self._side_column(side)
        offsets = []
        for name in self.fresh_sensors(self.latest_received):
            line = self.latest[name].line
            if line.neighbours is not None and len(line):
                offsets.append(line.neighbours[:, column] - line.lateral_raw)
        found = np.concatenate(offsets) if offsets else np.empty(0)
        return found[np.isfinite(found)]

    def select(self, side: str) -> tuple[bool, str]:
        """Move to the neighbouring windrow on ``side`` (left or right; nearest: to the one
        nearest the vehicle's axis, if that is a neighbour): the track is shifted onto it and
        must be confirmed (state switching, no guidance) before guidance resumes. Refused with
        the reason (``refusal``) when no neighbour is seen there: the current windrow is kept.
        While lost, it only says which windrow the next found is (``follow``). Returns
        (accepted, what it did)."""
        refused = self.refusal(side)
        if refused is not None:
            return self._selected(False, refused)
        if not self._following():
            return self._selected(True, f'{side}: the next windrow found is taken by that rule')
        s = self.settings
        shift, spread = self._nearest_shift() if side == NEAREST else self._shift_to(side)
        if shift == 0.0:
            return self._selected(True, 'nearest: the followed windrow is the nearest, kept')
        self.tracker.state = self.tracker.state + np.array([shift, 0.0, 0.0])
        # the shift is measured: as uncertain as the sensors' rows spread about it (two sensors
        # may put the neighbour centimetres apart), so the gate takes the new windrow's rows
        self.tracker.covariance = self.tracker.covariance + np.diag([spread, 0.0, 0.0])
        self.latest.clear()  # lines of the windrow left behind must not fuse with the new one's
        self.windrow.on_switch(f'switching {side} by {shift:+.2f} m: confirming', self.stamp or 0.0, self.odometer)
        return self._selected(True, f'{side}: switching by {shift:+.2f} m, confirming over {s.confirm_frames} frames')

    def refusal(self, side: str) -> str | None:
        """Why select(``side``) would be refused (None: it would not), changing nothing: not a
        side, or following and no neighbour seen on that side."""
        if side not in SIDES:
            return f"'{side}' is not one of {', '.join(SIDES)}"
        if side == NEAREST or not self._following():
            return None
        seen, needed = self._neighbour_offsets(side).size, self.settings.min_rows
        if seen >= needed:
            return None
        return (f'{side}: refused, no windrow seen on the {side} of the followed one ({seen} rows, {needed} needed; '
                'a grid wider than the windrow spacing sees them): kept')

    def _following(self) -> bool:
        return self.windrow.state != LOST and self.tracker.started

    def _shift_to(self, side: str) -> tuple[float, float]:
        """The shift onto the neighbour on ``side`` [m]: the median of the rows' offsets, and their
        variance [m^2] (0 with one row)."""
        offsets = self._neighbour_offsets(side)
        return float(np.median(offsets)), float(np.var(offsets)) if offsets.size > 1 else 0.0

    def _nearest_shift(self) -> tuple[float, float]:
        """The shift onto whichever of the followed windrow and its neighbours lies nearest the
        vehicle's axis at the look-ahead [m] (0: the followed one), and its variance [m^2]."""
        s = self.settings
        current = float(self.tracker.lateral_at(np.array([s.lookahead_distance]))[0])
        candidates = [(abs(current), 0.0, 0.0)]
        for side in (LEFT, RIGHT):
            if self._neighbour_offsets(side).size >= s.min_rows:
                shift, spread = self._shift_to(side)
                candidates.append((abs(current + shift), shift, spread))
        _, shift, spread = min(candidates)
        return shift, spread

    def _selected(self, accepted: bool, text: str) -> tuple[bool, str]:
        self.stats.selection = text
        return accepted, text

    def _on_wanted_side(self, line: Centerline) -> bool:
        """While lost, whether ``line`` (a found windrow) is one ``follow`` takes: any with
        nearest; with left / right one ahead (within AHEAD of the axis) or on that side. If not
        and a neighbour lies on that side, the next clouds look for that one (``wanted``)."""
        side = self.settings.follow
        if side == NEAREST or not len(line):
            return True
        left = float(np.median(self._left_of(line.lateral_raw)))
        if abs(left) <= AHEAD or (left > 0) == (side == LEFT):
            return True
        beside = line.neighbours[:, self._side_column(side)] if line.neighbours is not None else np.empty(0)
        beside = beside[np.isfinite(beside)]
        self.wanted = float(np.median(beside)) if beside.size >= self.settings.min_rows else None
        self.stats.selection = (f'follow {side}: the windrow found lies {abs(left):.2f} m to the '
                                f"{LEFT if left > 0 else RIGHT}, " + ('looking for the one beside it'
                                                                      if self.wanted is not None else 'not taken'))
        return False

    def fresh_sensors(self, received: float) -> list[str]:
        """Sensors whose latest line is recent (received) and not lagging (stamped) behind."""
        if not self.latest:
            return []
        newest = max(entry.stamp for entry in self.latest.values())
        limit = self.settings.stale_after
        fresh, self.stats.stale = [], {}
        for name in self.sensors:
            entry = self.latest.get(name)
            if entry is None:
                self.stats.stale[name] = 'no cloud yet'
            elif received - entry.received > limit:
                self.stats.stale[name] = f'last cloud {received - entry.received:.2f} s ago'
            elif newest - entry.stamp > limit:
                self.stats.stale[name] = f'stamps {newest - entry.stamp:.2f} s behind'
            else:
                fresh.append(name)
        return fresh

    def on_line(self, sensor: str, line: Centerline, stamp: float, received: float) -> FollowResult:
        """One sensor's centerline of the cloud stamped ``stamp`` (received at ``received``, any
        monotonic clock).

        Its rows are gated against the predicted track; the inliers replace the sensor's latest
        line; the fresh sensors' lines are fused row by row, and the fused rows update the track.
        A row in shadow is left out: its centroid is only what showed past a nearer part. A
        frame stamped far from the last (``jumped``) loses the windrow and starts a new track; a
        sensor stamped steadily behind the others (stale, see fresh_sensors) moves neither the
        track nor the state, and its frames give no guidance.
        Updating with the fused rows rather than with each sensor in turn keeps the sensors'
        small mutual offsets from zig-zagging the track; as each line takes part in about as many
        updates as there are fresh sensors, its variance is counted that many times.
        """
        s = self.settings
        if self.stamp is not None and self.jumped(stamp, sensor):  # a new start: found again, the track begun anew
            self.restart(f'{sensor} stamps jumped {stamp - self.stamp:+.2f} s: track restarted')
        # the detector's (fit_line); a line made elsewhere gets them from the same model
        sigma = line.sigma if line.sigma is not None else row_sigmas(line, s.row_sigma, sensor in s.stereo_sensors)
        speed, yaw_rate = self.motion(received)
        if self.stamp is not None and stamp > self.stamp:
            self.odometer += speed * (stamp - self.stamp)
        self.stamp = stamp if self.stamp is None else max(self.stamp, stamp)
        self.latest_received = received

        forward = line.forward_raw if line.forward_raw is not None else line.forward
        predicted_state, predicted_covariance = self.tracker.predicted(stamp, speed, yaw_rate)
        in_shadow = line.shadowed if line.shadowed is not None else np.zeros(len(line), dtype=bool)
        used = self.tracker.gate(forward, line.lateral_raw, sigma, s.outlier_gate,
                                 predicted_state, predicted_covariance) & ~in_shadow
        if self.windrow.state == LOST and int(used.sum()) >= s.min_rows and not self._on_wanted_side(line.take(used)):
            used = np.zeros_like(used)  # not the windrow ``follow`` asks for: neither tracked nor confirmed
        self.latest[sensor] = SensorLine(line.take(used), sigma[used], stamp, received)
        fresh = self.fresh_sensors(received)
        fused = fuse([(self.latest[name].line, self.latest[name].sigma) for name in fresh])
        if sensor not in fresh:
            # stamped further behind the newest than stale_after (its clock runs off the
            # others'): its line is kept, but neither the track nor the state moves on its time
            self._count(line, used, in_shadow)
            return FollowResult(fused, tuple(fresh), self.windrow.state, None)

        seen = int(used.sum()) >= s.min_rows
        seen_by_another = any(len(self.latest[name].line) >= s.min_rows for name in fresh if name != sensor)
        if seen or (self.tracker.started and len(fused)):
            self.tracker.update(stamp, fused.forward_raw, fused.lateral_raw, fused.sigma * np.sqrt(len(fresh)),
                                None, speed, yaw_rate)
        previous = self.windrow.state
        sigma_ahead = self.tracker.lateral_sigma_at(s.lookahead_distance) if self.tracker.started else math.inf
        state = self.windrow.on_frame(stamp, self.odometer, seen, sigma_ahead, seen_by_another)
        if state == LOST and (previous != LOST or not seen):
            self.tracker.reset()  # a new windrow starts a new track
        if state != LOST:
            self.wanted = None
        self._count(line, used, in_shadow)
        guidance = lookahead(self.tracker, s.lookahead_distance, stamp) if state not in NO_GUIDANCE else None
        return FollowResult(fused, tuple(fresh), state, guidance)

    def _count(self, line: Centerline, used: np.ndarray, in_shadow: np.ndarray) -> None:
        self.stats.frames += 1
        self.stats.rows_used += int(used.sum())
        self.stats.rows_in_shadow += int(in_shadow.sum())
        self.stats.rows_rejected += int(used.size - used.sum() - in_shadow.sum())
        if line.neighbour is not None and line.neighbour.size:
            others = line.neighbour[np.isfinite(line.neighbour)]
            self.stats.neighbour_rows = int(others.size)
            self.stats.neighbour_lateral = float(np.median(others)) if others.size else math.nan

    def check_inputs(self, received: float) -> str:
        """Called without a frame (a timer): when every sensor is silent the windrow is lost."""
        if self.latest and not self.fresh_sensors(received) and self.windrow.state != LOST:
            self.windrow.on_silence('no sensor is sending: ' + '; '.join(
                f'{k}: {v}' for k, v in self.stats.stale.items()))
            self.tracker.reset()
        return self.windrow.state

    def tracked_centerline(self) -> Centerline:
        """The tracked line at the grid's row centres (height 0: it is a line on the ground); empty while lost."""
        axis = self.rows.forward_axis
        if self.windrow.state == LOST or not self.tracker.started:
            return Centerline.empty(axis)
        forward = self.rows.centres
        lateral = self.tracker.lateral_at(forward)
        return Centerline(np.arange(forward.size), forward, lateral, np.zeros_like(forward), lateral, axis)
