"""The drive matrix (evaluation/drive_matrix.py): how a cell is scored, and a subset of its cells driven in
closed loop (all of them: `make drives`)."""

from __future__ import annotations

from dataclasses import replace
import math

import pytest

from windrow_centerline.detection.mount_correction import MountCheck
from windrow_centerline.evaluation.drive_matrix import (
    CASE_BY_NAME,
    CASES,
    MOUNT_CHECK_PERIOD,
    CellResult,
    DriveFrame,
    cells,
    drive,
    followed_windrows,
    score_cell,
)
from windrow_centerline.guidance.windrow_state import State

CASE = CASE_BY_NAME


def frames_on(errors: list[float], state: str = State.DETECTED, cross_track: float = 0.005) -> list[DriveFrame]:
    """Frames whose guidance lies ``error`` off a windrow straight ahead (windrow 0 at 0 m), the
    tractor ``cross_track`` off it, steered after each."""
    return [DriveFrame(sensor='ouster', stamp=0.15 * k, state=state, guidance=error, heading=0.0, truths=(0.0,),
                       in_view=True, odometer=0.42 * k, cross_track=cross_track, hay_cross_track=cross_track,
                       commanded=state == State.DETECTED) for k, error in enumerate(errors)]


def scored(case_name: str, frames: list[DriveFrame]) -> CellResult:
    result = CellResult(case_name, 'ouster')
    score_cell(CASE[case_name], frames, result, MountCheck(['zed'], MOUNT_CHECK_PERIOD, 30))
    return result


def test_a_cell_fails_on_each_missed_target_with_its_figure():
    assert scored('straight', frames_on([0.01, -0.01] * 25)).passed  # 7.5 s: settled for 2 s after the first 5
    off = scored('straight', frames_on([0.03, -0.03] * 25))
    assert off.failed == ['settled look-ahead RMSE 3.00 cm > 1.5 cm (50 frames)']
    lost_with_guidance = scored('straight', frames_on([0.0] * 10) + frames_on([0.0] * 2, State.LOST))
    assert any('while lost or switching' in why for why in lost_with_guidance.failed)
    empty = scored('100 m of empty field', [DriveFrame(sensor='ouster', stamp=0.0, state=State.DETECTED, guidance=0.4,
                                                       heading=0.0, truths=(math.nan,), in_view=False, odometer=0.0)])
    assert empty.failed == ['guidance in 1 frames without a windrow']
    never_lost = scored('headland', frames_on([0.0] * 10) + [
        DriveFrame(sensor='ouster', stamp=1.0 + 0.1 * k, state=State.DETECTED, guidance=0.0, heading=0.0, truths=(0.0,),
                   in_view=False, odometer=3.0 + 0.3 * k) for k in range(40)])
    assert any(why.startswith('lost inf m after the windrow left the grid') for why in never_lost.failed)
    no_switch = scored('select left mid-row', frames_on([0.0] * 5))
    assert any(why.startswith('switch confirmed after nan s') for why in no_switch.failed)


def test_a_cell_is_held_to_where_the_tractor_goes():
    assert scored('straight', frames_on([0.0] * 50, cross_track=0.01)).tractor_rmse_m == pytest.approx(0.01)
    off = scored('straight', frames_on([0.0] * 50, cross_track=0.02))  # the guidance on it, the tractor 2 cm off
    assert off.failed == ['tractor cross-track RMSE 2.00 cm / max 2.00 cm > 1.5 / 5 cm']
    never_settled = scored('0.5 m off', frames_on([0.0] * 50, cross_track=0.3))
    assert 'settled after inf s > 5 s' in never_settled.failed
    commanding_while_lost = frames_on([0.0] * 50) + [replace(f, commanded=True, guidance=math.nan)
                                                     for f in frames_on([0.0] * 3, State.LOST)]
    lost = scored('straight', commanding_while_lost)
    assert lost.commands_while_lost_or_switching == 3
    assert '3 steering commands while lost or switching' in lost.failed


def test_every_rig_drives_every_case_it_applies_to():
    pairs = cells()
    assert {rig for _, rig in pairs} == {'both', 'ouster', 'zed'}
    assert all((case.name, rig) in pairs for case in CASES for rig in case.rigs)
    assert ('ZED mounted 2 deg off', 'ouster') not in pairs  # an Ouster alone has no stereo mount to check


# The cell of `make test`: both sensors, one of them silent for two seconds, the tractor steered
# through it. Every cell (the switches, each sensor alone, the headland) is `make drives`' job: a
# cell costs one to three minutes, the matrix 35.
SUBSET = [('sensor stops and comes back', 'both')]


@pytest.mark.slow  # closed-loop drives rendered frame by frame at the sensors' rates (1-3 minutes each)
@pytest.mark.parametrize('case_name, rig', SUBSET, ids=[f'{c}-{r}' for c, r in SUBSET])
def test_a_matrix_cell_meets_the_guidance_targets(case_name, rig):
    case = CASE[case_name]
    frames, result = drive(case, rig)
    assert result.passed, result
    windrows = [w for w, _, _ in followed_windrows(frames)]
    assert windrows[-1] == case.windrow, windrows  # ends on the windrow asked for
    if case.selects:
        assert result.selections[0].startswith('right: refused') and result.selections[1].startswith('left: switching')
        assert windrows == [0, case.windrow]
    if case.steer_from is None:  # after the headland turn: the first windrow's end was lost, then the next found
        states = [f.state for f in frames]
        assert State.LOST in states[states.index(State.DETECTED):]
