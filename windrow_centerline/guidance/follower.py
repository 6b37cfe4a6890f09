"""From per-sensor centerlines to what a steering controller follows (no rclpy).

The Follower keeps each sensor's latest line, fuses the fresh ones row by row and feeds every
frame's rows to the tracked line (tracked_line); the windrow state (windrow_state) says whether it
is followed, and the selector (selection) which windrow: ``follow`` when one is found, select()
to move to a neighbour. The guidance is read off the tracked line at the look-ahead distance.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING, Sequence

import numpy as np

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.noise import row_sigmas
from windrow_centerline.guidance.fusion import FusedLine, fuse
from windrow_centerline.guidance.selection import WindrowSelector
from windrow_centerline.guidance.tracked_line import GridRows, Guidance, TrackedLine
from windrow_centerline.guidance.windrow_state import NO_GUIDANCE, State, WindrowState
from windrow_centerline.settings import GuidanceSettings

if TYPE_CHECKING:  # steering.py builds on this module
    from windrow_centerline.guidance.steering import SteeringCommand

# Frames stamped further than lost_timeout, and at least this [s], from the last one (either way)
# start anew: see Follower.jumped.
MIN_STAMP_JUMP = 0.5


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
    state: State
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

    def count(self, line: Centerline, used: np.ndarray, in_shadow: np.ndarray) -> None:
        """One frame's rows: used, in shadow, rejected; the other ridge beside them."""
        self.frames += 1
        self.rows_used += int(used.sum())
        self.rows_in_shadow += int(in_shadow.sum())
        self.rows_rejected += int(used.size - used.sum() - in_shadow.sum())
        if line.neighbour is not None and line.neighbour.size:
            others = line.neighbour[np.isfinite(line.neighbour)]
            self.neighbour_rows = int(others.size)
            self.neighbour_lateral = float(np.median(others)) if others.size else math.nan


class Follower:
    """The per-frame guidance pipeline for a set of sensors; feed it centerlines in arrival order."""

    def __init__(self, sensors: Sequence[str], rows: GridRows, settings: GuidanceSettings) -> None:
        self.sensors = list(sensors)
        self.latest: dict[str, SensorLine] = {}
        self.stats = FollowerStats()
        self.settings = settings
        self.track = TrackedLine(rows, settings)
        self.windrow = WindrowState(settings)
        self.selector = WindrowSelector(settings, rows.lateral_sign)
        self.latest_received = 0.0  # the receive time of the newest line

    def configure(self, rows: GridRows, settings: GuidanceSettings) -> None:
        """New settings; a changed grid or frame restarts the track."""
        self.settings = self.windrow.settings = self.selector.settings = settings
        self.selector.lateral_sign = rows.lateral_sign
        if self.track.configure(rows, settings):
            self.windrow.on_silence('settings changed')
            self.latest.clear()

    def restart(self, reason: str) -> None:
        """Lost, and the stamps of another time forgotten: the track, the latest lines (stamped
        ahead, they would make every new one stale), the newest stamp."""
        self.windrow.on_silence(reason)
        self.track.restart()
        self.latest.clear()

    def jumped(self, stamp: float, sensor: str | None = None) -> bool:
        """Whether ``stamp`` lies further than lost_timeout (and MIN_STAMP_JUMP) from the newest
        stamp, forward or back, and (given ``sensor``) from that sensor's own last one: a replay
        started again or looped, a recording resumed, a clock set. Nothing was seen in between;
        carried across the gap at the vehicle's speed the line would be kilometres off, and the
        ridge nearest it could be a neighbouring windrow. (A sensor whose clock runs steadily
        off the others' has not jumped: its lines are left out as stale, see fresh_sensors.)"""
        limit = max(self.settings.lost_timeout, MIN_STAMP_JUMP)
        newest = self.track.stamp
        if newest is None or abs(stamp - newest) <= limit:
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
        wanted = self.selector.wanted
        if not self.track.tracker.started:
            # lost, ``follow`` may have asked for the windrow beside the one found (see WindrowSelector.takes)
            return None if wanted is None else np.full(self.track.rows.centres.shape, wanted)
        if self.windrow.state == State.LOST and wanted is None:
            return None
        return self.track.lateral_at_rows(stamp, received)

    def _following(self) -> bool:
        return self.windrow.state != State.LOST and self.track.tracker.started

    def _fresh_lines(self) -> list[Centerline]:
        return [self.latest[name].line for name in self.fresh_sensors(self.latest_received)]

    def refusal(self, side: str) -> str | None:
        """Why select(``side``) would be refused (None: it would not), changing nothing."""
        return self.selector.refusal(side, self._following(), self._fresh_lines())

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
        move = self.selector.move(side, self._fresh_lines(), self.track.lateral_ahead())
        if move.shift == 0.0:
            return self._selected(True, 'nearest: the followed windrow is the nearest, kept')
        # the shift is measured: as uncertain as the sensors' rows spread about it (two sensors
        # may put the neighbour centimetres apart), so the gate takes the new windrow's rows
        self.track.shift(move.shift, move.variance)
        self.latest.clear()  # lines of the windrow left behind must not fuse with the new one's
        self.windrow.on_switch(f'switching {side} by {move.shift:+.2f} m: confirming', self.track.stamp or 0.0,
                               self.track.odometer)
        return self._selected(True, f'{side}: switching by {move.shift:+.2f} m, confirming over '
                                    f'{self.settings.confirm_frames} frames')

    def _selected(self, accepted: bool, text: str) -> tuple[bool, str]:
        self.stats.selection = text
        return accepted, text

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

    def _gated_rows(self, sensor: str, line: Centerline, sigma: np.ndarray, stamp: float,
                    motion: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """(used, in shadow) of ``line``'s rows: within the gate of the predicted track, not in
        shadow, and (while lost) of the windrow ``follow`` takes."""
        s = self.settings
        forward = line.forward_raw if line.forward_raw is not None else line.forward
        predicted_state, predicted_covariance = self.track.tracker.predicted(stamp, *motion)
        in_shadow = line.shadowed if line.shadowed is not None else np.zeros(len(line), dtype=bool)
        used = self.track.tracker.gate(forward, line.lateral_raw, sigma, s.outlier_gate,
                                       predicted_state, predicted_covariance) & ~in_shadow
        if self.windrow.state == State.LOST and int(used.sum()) >= s.min_rows:
            taken, decided = self.selector.takes(line.take(used))
            if not taken:  # not the windrow ``follow`` asks for: neither tracked nor confirmed
                self.stats.selection = decided
                used = np.zeros_like(used)
        return used, in_shadow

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
        newest = self.track.stamp
        if newest is not None and self.jumped(stamp, sensor):  # a new start: found again, the track begun anew
            self.restart(f'{sensor} stamps jumped {stamp - newest:+.2f} s: track restarted')
        # the detector's (fit_line); a line made elsewhere gets them from the same model
        sigma = line.sigma if line.sigma is not None else row_sigmas(line, s.row_sigma, sensor in s.stereo_sensors)
        motion = self.track.advance(stamp, received)
        self.latest_received = received
        used, in_shadow = self._gated_rows(sensor, line, sigma, stamp, motion)
        self.latest[sensor] = SensorLine(line.take(used), sigma[used], stamp, received)
        fresh = self.fresh_sensors(received)
        fused = fuse([(self.latest[name].line, self.latest[name].sigma) for name in fresh])
        self.stats.count(line, used, in_shadow)
        if sensor not in fresh:
            # stamped further behind the newest than stale_after (its clock runs off the
            # others'): its line is kept, but neither the track nor the state moves on its time
            return FollowResult(fused, tuple(fresh), self.windrow.state, None)
        state = self._update(sensor, fused, fresh, int(used.sum()) >= s.min_rows, stamp, motion)
        guidance = self.track.guidance(stamp) if state not in NO_GUIDANCE else None
        return FollowResult(fused, tuple(fresh), state, guidance)

    def _update(self, sensor: str, fused: FusedLine, fresh: list[str], seen: bool, stamp: float,
                motion: tuple[float, float]) -> State:
        """The track updated with the fused rows, then the windrow state with the frame."""
        tracker = self.track.tracker
        if seen or (tracker.started and len(fused)):
            tracker.update(stamp, fused.forward_raw, fused.lateral_raw, fused.sigma * np.sqrt(len(fresh)), None, *motion)
        seen_by_another = any(len(self.latest[name].line) >= self.settings.min_rows for name in fresh if name != sensor)
        previous = self.windrow.state
        state = self.windrow.on_frame(stamp, self.track.odometer, seen, self.track.sigma_ahead(), seen_by_another)
        if state == State.LOST and (previous != State.LOST or not seen):
            tracker.reset()  # a new windrow starts a new track
        if state != State.LOST:
            self.selector.wanted = None
        return state

    def check_inputs(self, received: float) -> State:
        """Called without a frame (a timer): when every sensor is silent the windrow is lost."""
        if self.latest and not self.fresh_sensors(received) and self.windrow.state != State.LOST:
            self.windrow.on_silence('no sensor is sending: ' + '; '.join(
                f'{k}: {v}' for k, v in self.stats.stale.items()))
            self.track.tracker.reset()
        return self.windrow.state

    def tracked_centerline(self) -> Centerline:
        """The tracked line at the grid's row centres; empty while lost."""
        if self.windrow.state == State.LOST:
            return Centerline.empty(self.track.rows.forward_axis)
        return self.track.centerline()
