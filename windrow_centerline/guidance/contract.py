"""The steering command's safety contract (no rclpy): whether the command of a cloud may be sent,
and why not (a reason that changes with the row, not with every cloud). Each row of the contract
table in docs/guidance.md is one branch of ``decide``, ``engage`` or ``on_clock``, and one row of
test/guidance/test_contract.py.

Where a row forbids a command, none is sent (not a zero-curvature command with a flag): the
controller's own command timeout (ros2_control's ``reference_timeout``, a velocity smoother's) sees
the commands stop and brings the tractor to its own safe state, and nothing downstream can take a
"hold straight" for guidance. The reason is kept in ``reason`` for the node's topics.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

from windrow_centerline.guidance.steering import SteeringCommand
from windrow_centerline.guidance.windrow_state import State
from windrow_centerline.settings import GuidanceSettings

# What the steering does, the first word of its status.
COMMANDING, HOLDING, DISENGAGED = 'commanding', 'holding', 'disengaged'
# The node's clock may step back this little [s] without it counting as a jump (a clock's jitter).
CLOCK_BACK_TOLERANCE = 1e-3
# Lost ends an engagement that has steered: the next windrow (after a headland, a gap too long,
# every sensor silent) is steered onto only when the driver engages again, as autosteer resumes a pass.
LOST_REASON = 'engage again on the next windrow'


@dataclass(frozen=True)
class RigStatus:
    """What the contract needs of the rig: whether it is known, and whether it is the packaged
    fallback (the node found neither urdf_file, robot_description nor /robot_description)."""

    known: bool
    fallback: bool


class SteeringContract:
    """Engaged or not, and whether each cloud's command goes out. ``engage`` on request;
    ``on_clock`` with the node's clock before each cloud and each diagnostics tick; ``decide``
    with each cloud's command; ``hold`` when there was no cloud to decide on (a timer)."""

    def __init__(self, settings: GuidanceSettings) -> None:
        self.settings = settings
        self.engaged = False
        self.status, self.reason = DISENGAGED, 'not engaged yet (call ~/engage)'
        self.last_stamp: float | None = None  # the last command's stamp
        self.clock: float | None = None  # the node's clock at the last look
        self.commands = 0
        self.refused = 0  # commands a row of the contract held back while engaged
        self.skipped = 0  # clouds whose command was not newer than one sent (no change of status)

    def configure(self, settings: GuidanceSettings) -> None:
        self.settings = settings

    def _set(self, status: str, reason: str) -> None:
        self.status, self.reason = status, reason

    def engage(self, on: bool, rig: RigStatus) -> tuple[bool, str]:
        """A request to engage (``on``) or disengage; (accepted, what it did)."""
        if not on:
            was = self.engaged
            self.engaged = False
            self._set(DISENGAGED, 'disengaged on request')
            return True, 'disengaged' if was else 'was not engaged'
        if rig.fallback:
            text = ('refused: the rig is the packaged fallback (no urdf_file, robot_description or '
                    '/robot_description): its extrinsics are another tractor\'s')
            return False, text
        if not rig.known:
            return False, 'refused: no rig yet (waiting for /robot_description)'
        if self.engaged:
            return True, 'already engaged'
        self.engaged, self.last_stamp = True, None
        self._set(HOLDING, 'engaged: waiting for the next cloud')
        return True, 'engaged: commanding from the next detected cloud on'

    def disengage(self, reason: str) -> None:
        """Disengaged by the node itself (``reason``: why), as on a clock jump."""
        if self.engaged:
            self.engaged = False
            self._set(DISENGAGED, reason)

    def on_clock(self, now: float) -> str | None:
        """The node's clock [s] now; the reason when it stepped back (a bag looping, a sim reset):
        the node then resets the tracker and is disengaged."""
        last, self.clock = self.clock, now
        if last is None or now >= last - CLOCK_BACK_TOLERANCE:
            return None
        reason = f'the clock jumped back {last - now:.2f} s: tracker reset, disengaged'
        self.last_stamp = None
        if self.engaged:
            self.engaged = False
        self._set(DISENGAGED, reason)
        return reason

    def decide(self, command: SteeringCommand | None, state: str, newest_stamp: float,
               odometry_configured: bool, odometry_fresh: bool) -> SteeringCommand | None:
        """The command to send after a cloud, or None with the reason in ``reason``: ``command``
        the law's (None: no guidance from this cloud), ``state`` the windrow's after it,
        ``newest_stamp`` the newest cloud stamp the follower has seen."""
        if not self.engaged:
            if self.status != DISENGAGED:
                self._set(DISENGAGED, 'not engaged')
            return None
        if self.last_stamp is not None and newest_stamp < self.last_stamp:
            self.disengage(f'cloud stamps went back {self.last_stamp - newest_stamp:.2f} s behind the last '
                           'command: tracker reset, disengaged')
            self.last_stamp = None
            return None
        if state == State.LOST:
            self.refused += 1
            self._lost('windrow lost')
            return None
        why = self._forbidden(command, state, odometry_configured, odometry_fresh)
        if why is not None or command is None:  # _forbidden says why when there is no command
            self.refused += 1
            self._set(HOLDING, why or 'no command')
            return None
        if command.stamp < newest_stamp or (self.last_stamp is not None and command.stamp <= self.last_stamp):
            # a cloud stamped behind the newest (the sensors' stamps interleave) or one already
            # answered: the newer command stands, so the status does not change
            self.skipped += 1
            return None
        self.last_stamp = command.stamp
        self.commands += 1
        self._set(COMMANDING, 'engaged, windrow detected')
        return command

    def _forbidden(self, command: SteeringCommand | None, state: str, odometry_configured: bool,
                   odometry_fresh: bool) -> str | None:
        """Which row of the contract holds ``command`` back, or None."""
        s = self.settings
        if state == State.SWITCHING:
            return 'switching windrow: no target yet'
        if state == State.UNCERTAIN:
            return 'windrow uncertain'
        if state != State.DETECTED:
            return f'windrow {state}'
        if odometry_configured and not odometry_fresh:
            return f'odometry stale (none within odometry_timeout {s.odometry_timeout:g} s)'
        if command is None:
            return 'no guidance from this cloud (its sensor is stale)'
        if not s.min_steering_speed <= command.speed <= s.max_steering_speed:
            return (f'speed outside [{s.min_steering_speed:g}, {s.max_steering_speed:g}] m/s '
                    '(min_steering_speed, max_steering_speed)')
        if not math.isfinite(command.curvature):
            return 'the law gave no finite curvature'
        return None

    def _lost(self, why: str) -> None:
        """The windrow lost: an engagement that has steered ends (the next windrow is steered onto
        only when engaged again); one still waiting for its first windrow waits on."""
        if self.last_stamp is not None:
            self.disengage(f'{why}: {LOST_REASON}')
        else:
            self._set(HOLDING, f'{why}: waiting for a windrow to steer onto')

    def hold(self, reason: str, lost: bool = False) -> None:
        """No cloud to decide on (the timer found every sensor silent; ``lost``: the windrow
        with them): while engaged, holding, or as lost."""
        if not self.engaged:
            return
        if lost:
            self._lost(reason)
        else:
            self._set(HOLDING, reason)
