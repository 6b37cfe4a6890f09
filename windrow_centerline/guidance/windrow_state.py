"""Whether the windrow is followed: detected / uncertain / lost with hysteresis, and switching
while the follower moves to a neighbour (no rclpy)."""

from __future__ import annotations

from windrow_centerline.choices import Choice
from windrow_centerline.settings import GuidanceSettings


class State(Choice):
    """The windrow state the node publishes on ~/state."""

    DETECTED = 'detected'
    UNCERTAIN = 'uncertain'
    LOST = 'lost'
    SWITCHING = 'switching'


NO_GUIDANCE = (State.LOST, State.SWITCHING)  # the states in which no look-ahead target is given
CONFIRMING = (State.LOST, State.SWITCHING)  # the states that wait for confirm_frames frames


class WindrowState:
    """detected / uncertain / lost with hysteresis.

    lost -> detected after ``confirm_frames`` frames in a row see the windrow; detected ->
    uncertain on a frame that does not (or when the look-ahead is too uncertain); uncertain
    -> lost after ``lost_distance`` of travel or ``lost_timeout`` without seeing it. switching
    (moving to a neighbouring windrow) is confirmed as lost is, and lost as uncertain is.
    """

    def __init__(self, settings: GuidanceSettings) -> None:
        self.settings = settings
        self.state = State.LOST
        self.streak = 0
        self.last_seen: tuple[float, float] | None = None  # (stamp, odometer)
        self.changes = 0
        self.reason = 'no windrow seen yet'

    def _set(self, state: State, reason: str) -> None:
        if state != self.state:
            self.changes += 1
        self.state, self.reason = state, reason

    def on_frame(self, stamp: float, odometer: float, seen: bool, lateral_sigma: float,
                 seen_by_another: bool = False) -> State:
        """One sensor's frame: ``seen`` whether its rows saw the windrow, ``seen_by_another``
        whether another fresh sensor's latest line did. While confirming (lost or switching), a
        frame that misses what another sensor still sees changes nothing: one sensor's rows gated
        out (two sensors placing a neighbour centimetres apart) must not restart the count."""
        if not seen and seen_by_another and self.state in CONFIRMING:
            return self.state
        if seen:
            self._on_seen(stamp, odometer, lateral_sigma)
        else:
            self._on_missed(stamp, odometer)
        return self.state

    def _on_seen(self, stamp: float, odometer: float, lateral_sigma: float) -> None:
        s = self.settings
        self.streak += 1
        self.last_seen = (stamp, odometer)
        if self.state in CONFIRMING and self.streak < s.confirm_frames:
            self.reason = f'confirming: {self.streak} of {s.confirm_frames} frames'
        elif lateral_sigma > s.uncertain_sigma:
            self._set(State.UNCERTAIN, f'look-ahead uncertain: +-{lateral_sigma:.3f} m')
        else:
            self._set(State.DETECTED, 'windrow in view')

    def _on_missed(self, stamp: float, odometer: float) -> None:
        s = self.settings
        self.streak = 0
        if self.state == State.LOST:
            self.reason = 'no windrow in view'
            return
        since_stamp, since_odometer = self.last_seen if self.last_seen else (stamp, odometer)
        travelled, waited = odometer - since_odometer, stamp - since_stamp
        if travelled >= s.lost_distance or waited >= s.lost_timeout:
            self._set(State.LOST, f'not seen for {travelled:.2f} m / {waited:.2f} s')
        elif self.state != State.SWITCHING:
            self._set(State.UNCERTAIN, f'not seen for {travelled:.2f} m')

    def on_switch(self, reason: str, stamp: float, odometer: float) -> None:
        """A move to a neighbouring windrow began: no guidance until confirm_frames frames see it."""
        self.streak = 0
        self.last_seen = (stamp, odometer)
        self._set(State.SWITCHING, reason)

    def on_silence(self, reason: str) -> None:
        self.streak = 0
        self._set(State.LOST, reason)
