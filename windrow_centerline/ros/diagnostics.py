"""The node's diagnostics: each status built from the state it reports, nothing kept here but the
process clock's last reading."""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np

from windrow_centerline.detection.mount_correction import MountCheck, mount_problems
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.guidance.contract import HOLDING, SteeringContract
from windrow_centerline.guidance.follower import Follower, FollowResult
from windrow_centerline.guidance.steering import Steering
from windrow_centerline.guidance.windrow_state import NO_GUIDANCE, State
from windrow_centerline.ros.monitor import SensorMonitor
from windrow_centerline.ros.node_parameters import NodeSettings
from windrow_centerline.ros.rclpy_messages import diagnostic_status
from windrow_centerline.ros.rig import Rig


def extrinsics_status(prefix: str, rig: Rig) -> DiagnosticStatus:
    """Where the extrinsics come from, each sensor frame resolved or why not; WARN on a problem."""
    problem = rig.problem or rig.note
    return diagnostic_status(
        f'{prefix}: extrinsics', rig.source, 1 if problem else 0,
        problem or f'{len(rig.extrinsics)} sensor frames resolved',
        {'source': rig.source, 'target_frame': rig.target_frame, 'reloads': str(rig.reloads),
         **{f'frame_{frame}': ('ok' if isinstance(t, RigidTransform) else str(t))
            for frame, t in rig.extrinsics.items()}})


def guidance_status(prefix: str, state: str, follower: Follower, last: FollowResult | None,
                    settings: NodeSettings, odometry_topic: str, now: float) -> DiagnosticStatus:
    """The windrow state and why, what the follower used and refused, the latest guidance."""
    windrow, stats = follower.windrow, follower.stats
    values = {
        'state': state, 'reason': windrow.reason, 'state_changes': str(windrow.changes),
        'fused_sensors': ', '.join(last.fused_sensors) if last else '',
        **{f'stale_{name}': why for name, why in stats.stale.items()},
        'frames': str(stats.frames), 'rows_used': str(stats.rows_used), 'rows_rejected_outliers': str(stats.rows_rejected),
        'rows_in_shadow': str(stats.rows_in_shadow),
        'neighbour_rows': str(stats.neighbour_rows),
        'neighbour_lateral_m': 'none' if np.isnan(stats.neighbour_lateral) else f'{stats.neighbour_lateral:.3f}',
        'follow': settings.guidance.follow, 'last_selection': stats.selection or 'none',
        'motion': (f'odometry {odometry_topic}' if follower.track.odometry_fresh(now)
                   else f'assumed {settings.guidance.vehicle_speed} m/s'),
    }
    if last is not None and last.guidance is not None and state not in NO_GUIDANCE:
        g = last.guidance
        values.update(lateral_error_m=f'{g.lateral:.4f}', heading_error_rad=f'{g.heading:.4f}',
                      curvature_per_m=f'{g.curvature:.5f}', lateral_sigma_m=f'{g.lateral_sigma:.4f}')
    level = 0 if state == State.DETECTED else 1
    return diagnostic_status(f'{prefix}: guidance', 'guidance', level, f'{state}: {windrow.reason}', values)


def steering_status(prefix: str, contract: SteeringContract, steering: Steering, rig: Rig,
                    settings: NodeSettings) -> DiagnosticStatus:
    """Whether the steering command goes out and why not (the contract's row); WARN while engaged
    and holding, as a controller then sees no commands."""
    g = settings.guidance
    values = {'status': contract.status, 'reason': contract.reason, 'engaged': str(contract.engaged).lower(),
              'law': g.steering_law, 'commands': str(contract.commands), 'held_back': str(contract.refused),
              'not_newer': str(contract.skipped),
              'rig_changes_refused': str(rig.refused),
              'limits': f'|curvature| <= {g.max_curvature:g} 1/m, {g.max_curvature_rate:g} 1/m/s, '
                        f'speed [{g.min_steering_speed:g}, {g.max_steering_speed:g}] m/s'}
    if contract.last_stamp is not None:
        values.update(last_command_stamp=f'{contract.last_stamp:.3f}', last_curvature_per_m=f'{steering.limits.last:.5f}')
    level = 1 if contract.engaged and contract.status == HOLDING else 0
    return diagnostic_status(f'{prefix}: steering', 'steering', level, f'{contract.status}: {contract.reason}', values)


def mount_status(prefix: str, check: MountCheck, sensor_names: list[str], settings: NodeSettings) -> DiagnosticStatus:
    """Each stereo sensor's ground against the LiDAR's (MountCheck): WARN when a median offset
    passes mount_warn_height or mount_warn_angle, as a camera knocked out of place does."""
    warn_height, warn_angle = settings.mount_warn_height, settings.mount_warn_angle
    name = f'{prefix}: mount check'
    stereo = [s for s in sensor_names if s in settings.detector.stereo_sensors]
    lidars = [s for s in sensor_names if s not in settings.detector.stereo_sensors]
    if check.period <= 0 or not stereo or not lidars:
        why = 'off (mount_check_period 0)' if check.period <= 0 else 'no stereo sensor and LiDAR to compare'
        return diagnostic_status(name, 'mount check', 0, why, {})
    values = {'reference': check.reference[0] if check.reference else lidars[0]}
    problems, waiting = [], []
    for sensor in stereo:
        offset, pairs = check.estimate(sensor)
        values[f'{sensor}_pairs'] = str(pairs)
        values[f'{sensor}_pairs_without_ground'] = str(check.without_ground.get(sensor, 0))
        if sensor in check.no_ground:
            values[f'{sensor}_last_without_ground'] = check.no_ground[sensor]
        if offset is None:
            waiting.append(sensor)
            continue
        values.update({f'{sensor}_ground_height_m': f'{offset.height:.3f}',
                       f'{sensor}_ground_pitch_rad': f'{offset.pitch:.4f}',
                       f'{sensor}_ground_roll_rad': f'{offset.roll:.4f}'})
        off = mount_problems(offset, warn_height, warn_angle)
        if off:
            problems.append(f"{sensor} ground off the {values['reference']}'s: {', '.join(off)}")
    if problems:
        text = '; '.join(problems) + ' (has the camera moved? windrow_centerline_calibrate corrects its mount)'
        return diagnostic_status(name, 'mount check', 1, text, values)
    text = (f"waiting for frame pairs of {', '.join(waiting)}" if waiting
            else f"stereo ground within {warn_height * 100:g} cm and {math.degrees(warn_angle):.2f} deg of the "
                 f"{values['reference']}'s")
    return diagnostic_status(name, 'mount check', 0, text, values)


class ProcessClock:
    """The node process's CPU time: its share of one core since the last status, and the running
    totals (of the process, and of the executor's thread that runs every callback), so a tool can
    take the share over any stretch and split it (make hil)."""

    def __init__(self) -> None:
        self.last = (time.process_time(), time.monotonic())  # (CPU, clock) at the last status

    def status(self, prefix: str, now: float, callbacks_s: float) -> DiagnosticStatus:
        """``callbacks_s``: the cloud callbacks' running total of time."""
        cpu = time.process_time()
        last_cpu, last_now = self.last
        share = 100.0 * (cpu - last_cpu) / (now - last_now) if now > last_now else float('nan')
        self.last = (cpu, now)
        return diagnostic_status(f'{prefix}: process', 'process', 0, f'{share:.1f} % of one core',
                                 {'cpu_percent': f'{share:.1f}', 'cpu_s': f'{cpu:.4f}', 'clock_s': f'{now:.4f}',
                                  'executor_thread_cpu_s': f'{time.thread_time():.4f}',
                                  'cloud_callbacks_s': f'{callbacks_s:.4f}'})


def sensor_status(prefix: str, sensor: str, monitor: SensorMonitor, now: float) -> DiagnosticStatus:
    """One sensor's stream: rate, processing time, rejections (SensorMonitor)."""
    level, text, values = monitor.status(now)
    return diagnostic_status(f'{prefix}: {sensor}', sensor, level, text, values)
