"""windrow_centerline_drives: the drive matrix, every feature with every rig in closed loop.

Each cell is a simulated drive steered by the pipeline's steering command through a lagging,
rate-limited steering actuator, the sensors at their recorded rates (Ouster 18.3 Hz, ZED 23.5 Hz,
each with its own stamps), held to the guidance targets and to the tractor's cross-track
(docs/guidance.md, "The drive matrix"). ``--replay DIR``: the matrix's scenarios also written as
slices and replayed through the running node (open loop), each rig's node, every cloud answered.
Exit status 1 when a cell or a replay fails.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys

from windrow_centerline.cli_support.cluster import CLUSTER_HELP, Runner
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.cli_support.ros_life import ros_session
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation.drive_matrix import (
    CASE_BY_NAME,
    CASE_NAMES,
    CASES,
    RATES,
    RIGS,
    CellResult,
    cells,
    run_cell,
)
from windrow_centerline.io.files import write_atomically
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros_tools.bag_replay import ReplayOptions, replays_through_node, sensor_topics
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.slices import SliceOptions, write_scenario_slice

PROG = 'windrow_centerline_drives'


def _cm(value: float) -> str:
    return f'{value * 100:.2f}' if math.isfinite(value) else '-'


def table(results: list[CellResult]) -> str:
    """The matrix as a markdown table: one row per case and rig, its figures and verdict."""
    lines = ['| case | rig | settled look-ahead RMSE cm (frames) | tractor RMSE / p95 / max cm | from the hay cm | settle s '
             '| commands | switch s | lost after m | mount check | verdict |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for r in results:
        verdict = 'pass' if r.passed else 'FAIL: ' + '; '.join(r.failed)
        if r.passed and CASE_BY_NAME[r.case].no_target:
            verdict = 'pass (RMSE reported, no target)'
        switch = f'{r.switch_s:.2f}' if math.isfinite(r.switch_s) else '-'
        lost = f'{r.lost_after_m:.2f}' if math.isfinite(r.lost_after_m) else '-'
        tractor = ' / '.join(_cm(v) for v in (r.tractor_rmse_m, r.tractor_p95_m, r.tractor_max_m))
        settle = f'{r.settle_s:.1f}' if math.isfinite(r.settle_s) else '-'
        lines.append(f'| {r.case} | {r.rig} | {_cm(r.settled_rmse_m)} ({r.settled_frames}) | {tractor} | '
                     f'{_cm(r.tractor_hay_rmse_m)} | {settle} | '
                     f'{r.commands} | {switch} | {lost} | {r.mount_warning or "-"} | {verdict} |')
    shown = dict.fromkeys(r.case for r in results if CASE_BY_NAME[r.case].no_target)
    lines += [f'\n{case}: no target, {CASE_BY_NAME[case].no_target}.' for case in shown]
    return '\n'.join(lines)


# The slices replayed: each scenario of the matrix (its features that need closed loop or a request
# mid-row are the matrix's), a few seconds of it.
REPLAY_SECONDS = 2.5


def _replay_slice(folder: Path, scenario: str, raw_zed: bool) -> Path:
    """A slice of ``scenario`` (the matrix's seed 3, both sensors at their rates), written once."""
    bag = folder / f"{scenario}{'_raw_zed' if raw_zed else ''}"
    if not bag.exists():
        write_scenario_slice(bag, build(scenario, REPLAY_SECONDS, 3), 3, 'mcap',
                             options=SliceOptions(ouster_columns=512, ouster_rate=RATES['ouster'],
                                                  zed_rate=RATES['zed'], raw_zed=raw_zed))
    return bag


def replay_scenarios() -> list[tuple[str, bool]]:
    """The slices replayed: (scenario, raw ZED cloud), each once."""
    return list(dict.fromkeys((case.scenario, case.raw_zed) for case in CASES))


def replay_every_rig(folder: Path) -> list[str]:
    """Each scenario's slice replayed at 1x through a node of each rig (``sensors`` set to it);
    returns what failed: a cloud not answered, a node that stopped."""
    failed = []
    with ros_session(tuned=False):  # the drives simulated in this process afterwards, as without --replay
        for rig, sensors in RIGS.items():
            mine = {topic: sensor for topic, sensor in sensor_topics([]).items() if sensor in sensors}
            node_args = ['-p', f'urdf_file:={config_file(DEFAULT_URDF)}', '-p', f"sensors:=[{','.join(sensors)}]"]
            bags = (_replay_slice(folder, scenario, raw_zed) for scenario, raw_zed in replay_scenarios()
                    if 'zed' in sensors or not raw_zed)
            options = ReplayOptions(rate=1.0, warmup=0.5, progress=False, topics=tuple(mine))
            replayed = None
            for replayed in replays_through_node(bags, node_args, mine, folder / f'node_{rig}', options):
                answered = {s: f"{row['frames_out']}/{row['frames_in']}" for s, row in replayed.report.items()}
                print(f'replay {replayed.bag.name:22s} {rig:7s}: answered '
                      + ', '.join(f'{s} {a}' for s, a in answered.items()))
                failed += [f'{replayed.bag.name} {rig}: {s} {row["dropped"]} of {row["frames_in"]} clouds unanswered'
                           for s, row in replayed.report.items() if row['dropped'] or not row['frames_in']]
            if replayed is not None and not replayed.node_running:
                failed.append(f'the {rig} node stopped: {replayed.node_log[-2000:]}')
    return failed


# a rig's rendering cost per second of drive, relative (a ZED frame costs about three Ouster frames)
RIG_COST = {'both': 4.0, 'ouster': 1.0, 'zed': 3.0}


def _cost(case_name: str, rig: str) -> float:
    case = CASE_BY_NAME[case_name]
    return (case.seconds - case.start) * RIG_COST[rig]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('--cases', nargs='+', choices=CASE_NAMES, metavar='CASE',
                        help=f"the cases to drive (default: all): {', '.join(repr(n) for n in CASE_NAMES)}")
    parser.add_argument('--rigs', nargs='+', choices=tuple(RIGS), help='the rigs (default: all)')
    parser.add_argument('--cluster', help=CLUSTER_HELP)
    parser.add_argument('--json', type=Path, help='also write every cell\'s figures here')
    parser.add_argument('--replay', type=Path, metavar='DIR',
                        help='also replay the scenarios through the running node of each rig (slices written in DIR)')
    parser.add_argument('--no-drives', action='store_true', help='only the replays (with --replay)')
    args = parser.parse_args(argv)
    replay_failed: list[str] = []
    jobs = cells(args.cases, args.rigs)
    # the longest drives first, so no worker is left with one at the end; the table in matrix order
    by_cost = sorted(range(len(jobs)), key=lambda i: -_cost(*jobs[i]))
    try:
        with Runner(args.cluster) as runner:
            runner.announce()
            if args.replay:
                args.replay.mkdir(parents=True, exist_ok=True)
                replay_failed = replay_every_rig(args.replay)
                print('\n'.join(replay_failed) or 'every cloud of every replay answered')
                if args.no_drives:
                    return 1 if replay_failed else 0
            finished = runner.map(run_cell, [jobs[i] for i in by_cost], 'drives')
        results = [result for _, result in sorted(zip(by_cost, finished), key=lambda pair: pair[0])]
    except (WindrowError, OSError) as err:
        return refuse(PROG, err)
    print(table(results))
    failed = [r for r in results if not r.passed]
    print(f'\n{len(results) - len(failed)} passed, {len(failed)} failed')
    if args.json:
        write_atomically(args.json, json.dumps([vars(r) for r in results], indent=2, default=float) + '\n')
    return 1 if failed or replay_failed else 0


if __name__ == '__main__':
    sys.exit(main())
