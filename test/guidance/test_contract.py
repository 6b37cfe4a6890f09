"""The steering command's safety contract, row by row (docs/guidance.md's table): each row is a
situation and whether a command goes out, and why not."""

from __future__ import annotations

from dataclasses import dataclass, replace

import pytest

from windrow_centerline.guidance.contract import COMMANDING, DISENGAGED, HOLDING, RigStatus, SteeringContract
from windrow_centerline.guidance.steering import SteeringCommand
from windrow_centerline.guidance.windrow_state import State
from windrow_centerline.settings import GuidanceSettings

SETTINGS = GuidanceSettings()
RIG = RigStatus(known=True, fallback=False)


def command(stamp: float = 10.0, speed: float = 2.78, curvature: float = 0.01) -> SteeringCommand:
    return SteeringCommand(stamp, curvature, speed, 'trail')


@dataclass(frozen=True)
class Row:
    """One row of the contract: the situation after a cloud, and what goes out."""

    name: str
    command: SteeringCommand | None = command()
    state: str = State.DETECTED
    newest_stamp: float = 10.0
    engaged: bool = True
    odometry_configured: bool = False
    odometry_fresh: bool = False
    commands: bool = False  # whether the command goes out
    reason: str = ''  # what the reason says (a part of it)
    status: str = HOLDING
    skipped: bool = False  # not newer than a command: none goes out, and the status stands


ROWS = (
    Row('engaged and detected', commands=True, status=COMMANDING, reason='detected'),
    Row('engaged and detected, odometry configured and fresh', odometry_configured=True, odometry_fresh=True,
        commands=True, status=COMMANDING),
    Row('disengaged', engaged=False, status=DISENGAGED, reason='not engaged'),
    Row('uncertain', state=State.UNCERTAIN, reason='uncertain'),
    Row('switching without a target yet', command=None, state=State.SWITCHING, reason='switching'),
    Row('switching (a command given anyway)', state=State.SWITCHING, reason='switching'),
    Row('lost before the first command (engaged, waiting for a windrow)', command=None, state=State.LOST,
        reason='waiting for a windrow'),
    Row('a stale sensor\'s cloud (no guidance from it)', command=None, reason='stale'),
    Row('odometry configured and stale', odometry_configured=True, odometry_fresh=False, reason='odometry stale'),
    Row('guidance older than the newest cloud', command=command(stamp=9.95), newest_stamp=10.0, skipped=True,
        reason='waiting for the next cloud'),
    Row('speed below min_steering_speed', command=command(speed=0.1), reason='min_steering_speed'),
    Row('speed above max_steering_speed', command=command(speed=8.0), reason='max_steering_speed'),
    Row('no finite curvature', command=command(curvature=float('nan')), reason='finite'),
)


def contract_for(row: Row) -> SteeringContract:
    contract = SteeringContract(SETTINGS)
    if row.engaged:
        assert contract.engage(True, RIG)[0]
    return contract


@pytest.mark.parametrize('row', ROWS, ids=[row.name for row in ROWS])
def test_contract_row(row: Row) -> None:
    contract = contract_for(row)
    sent = contract.decide(row.command, row.state, row.newest_stamp, row.odometry_configured, row.odometry_fresh)
    assert (sent is not None) == row.commands, contract.reason
    if row.commands:
        assert sent == row.command
    assert contract.status == row.status
    assert row.reason in contract.reason
    assert contract.commands == int(row.commands)
    assert contract.skipped == int(row.skipped)


def test_every_forbidding_row_holds_back_even_after_commands() -> None:
    """A forbidding row after commanding: nothing goes out, and commanding resumes after it."""
    for row in ROWS:
        if row.commands or not row.engaged or row.skipped or row.state == State.LOST:
            continue
        contract = contract_for(row)
        assert contract.decide(command(stamp=9.0), State.DETECTED, 9.0, row.odometry_configured, True) is not None
        situation = replace(row.command, stamp=row.command.stamp) if row.command is not None else None
        assert contract.decide(situation, row.state, row.newest_stamp, row.odometry_configured,
                               row.odometry_fresh) is None, row.name
        assert contract.status == HOLDING and row.reason in contract.reason, row.name
        assert contract.decide(command(stamp=11.0), State.DETECTED, 11.0, row.odometry_configured, True) is not None, row.name


def test_never_the_same_command_twice_nor_an_older_one() -> None:
    contract = contract_for(Row('x'))
    first = command(stamp=10.0)
    assert contract.decide(first, State.DETECTED, 10.0, False, False) is first
    assert contract.decide(first, State.DETECTED, 10.0, False, False) is None
    # the ZED's cloud stamped 30 ms behind the Ouster's, arriving after it
    assert contract.decide(command(stamp=9.97), State.DETECTED, 10.0, False, False) is None
    assert contract.commands == 1 and contract.skipped == 2
    assert contract.status == COMMANDING  # the command sent stands: no flapping of the status


def test_lost_after_steering_disengages_and_the_next_windrow_needs_engaging() -> None:
    contract = contract_for(Row('x'))
    assert contract.decide(command(stamp=10.0), State.DETECTED, 10.0, False, False) is not None
    assert contract.decide(None, State.LOST, 10.05, False, False) is None
    assert not contract.engaged and contract.status == DISENGAGED and 'engage again' in contract.reason
    assert contract.decide(command(stamp=12.0), State.DETECTED, 12.0, False, False) is None  # the next windrow
    assert contract.engage(True, RIG)[0]
    assert contract.decide(command(stamp=12.1), State.DETECTED, 12.1, False, False) is not None


def test_the_packaged_rig_never_engages() -> None:
    contract = SteeringContract(SETTINGS)
    accepted, text = contract.engage(True, RigStatus(known=True, fallback=True))
    assert not accepted and 'packaged fallback' in text
    assert not contract.engaged
    assert contract.decide(command(), State.DETECTED, 10.0, False, False) is None


def test_no_rig_yet_never_engages() -> None:
    contract = SteeringContract(SETTINGS)
    accepted, text = contract.engage(True, RigStatus(known=False, fallback=False))
    assert not accepted and 'no rig' in text and not contract.engaged


def test_disengaged_at_start_and_on_request() -> None:
    contract = SteeringContract(SETTINGS)
    assert not contract.engaged and contract.status == DISENGAGED
    assert contract.engage(True, RIG) == (True, 'engaged: commanding from the next detected cloud on')
    assert contract.engage(False, RIG)[0]
    assert not contract.engaged and contract.decide(command(), State.DETECTED, 10.0, False, False) is None


def test_the_clock_jumping_back_disengages() -> None:
    contract = contract_for(Row('x'))
    assert contract.on_clock(100.0) is None
    assert contract.on_clock(100.5) is None
    assert contract.on_clock(100.5 - 0.5e-3) is None  # a jitter within the tolerance
    jumped = contract.on_clock(40.0)
    assert jumped is not None and 'jumped back' in jumped
    assert not contract.engaged and contract.status == DISENGAGED
    assert contract.decide(command(), State.DETECTED, 10.0, False, False) is None


def test_the_stamps_going_back_disengages() -> None:
    """A bag looping without sim time: the clock runs on, the stamps go back (the follower restarted)."""
    contract = contract_for(Row('x'))
    assert contract.decide(command(stamp=50.0), State.DETECTED, 50.0, False, False) is not None
    assert contract.decide(command(stamp=1.0), State.DETECTED, 1.0, False, False) is None
    assert not contract.engaged and 'went back' in contract.reason


def test_every_sensor_stale_holds_and_with_the_windrow_lost_disengages() -> None:
    contract = contract_for(Row('x'))
    contract.hold('every sensor stale (no cloud yet)', lost=True)  # engaged before the clouds come
    assert contract.engaged and contract.status == HOLDING and 'waiting for a windrow' in contract.reason
    assert contract.decide(command(), State.DETECTED, 10.0, False, False) is not None
    contract.hold('every sensor stale (ouster: last cloud 0.60 s ago)')
    assert contract.engaged and contract.status == HOLDING and 'stale' in contract.reason
    contract.hold('every sensor stale (ouster: last cloud 1.10 s ago)', lost=True)
    assert not contract.engaged and contract.status == DISENGAGED and 'engage again' in contract.reason
    disengaged = SteeringContract(SETTINGS)
    disengaged.hold('every sensor stale')
    assert disengaged.status == DISENGAGED
