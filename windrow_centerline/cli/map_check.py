"""windrow_centerline_map_check: the truth-free figure against the truth, on simulated drives.

  windrow_centerline_map_check BAG [BAG ...] [--sweep NAME=V1,V2 ...] [--json FILE] [--cluster ...]

Each BAG is a simulated slice (its GNSS/INS and its truth). Per drive and sensor: the consistency to
the map (windrow_centerline_map's figure) beside the RMSE against the truth, rows 4-10 m ahead; with
--sweep, every setting ranked by each, and whether the truth-free ranking picks the truth's best or
one within 0.1 cm of it (see evaluation/map_validation.py for how the two relate).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
from typing import Any

from windrow_centerline.cli.windrow_map import chunked_lines
from windrow_centerline.cli_support.arguments import sweep_combinations, values_from
from windrow_centerline.cli_support.cluster import CLUSTER_HELP, Runner
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation.map_validation import combine, drive_figures, picks
from windrow_centerline.io.bag_poses import read_pose_track
from windrow_centerline.io.files import write_atomically

PROG = 'windrow_centerline_map_check'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('bags', nargs='+', type=Path)
    parser.add_argument('--params', type=Path, help='node params file: the detector settings')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE')
    parser.add_argument('--sweep', nargs='+', default=[], metavar='NAME=V1,V2', help='values to try (all combinations)')
    parser.add_argument('--pose-topic', metavar='TOPIC', help='the pose topic (default: found by type)')
    parser.add_argument('--json', type=Path)
    parser.add_argument('--cluster', help=CLUSTER_HELP)
    args = parser.parse_args(argv)
    try:
        swept, combos = sweep_combinations(values_from(args.params, args.set), args.sweep)
        tracks = {str(bag): read_pose_track(bag, args.pose_topic) for bag in args.bags}
        with Runner(args.cluster) as runner:
            runner.announce()
            lines = chunked_lines(runner, args.bags, combos)
    except WindrowError as err:
        return refuse(PROG, err)
    per_drive = {bag: [drive_figures(tracks[bag], setting) for setting in settings] for bag, settings in lines.items()}
    if not all(truth for drive in per_drive.values() for _, truth in drive):
        return refuse(PROG, 'a bag has no truth (/ground_truth/centerline): this check needs simulated drives')
    settings = [combine(values, [drive[index] for drive in per_drive.values()]) for index, values in enumerate(combos)]
    chosen = picks(settings)
    shown = chosen['by_consistency']  # per drive: the setting the truth-free figure picks (the only one without --sweep)
    print(f"\n{'drive':34s} {'sensor':7s} {'consistency cm':>15s} {'truth RMSE cm':>14s}   (the truth-free pick)")
    report: dict[str, Any] = {'drives': {}, 'settings': []}
    for bag, drive in per_drive.items():
        figures = combine(combos[shown], [drive[shown]])
        report['drives'][bag] = {'consistency_m': figures.consistency, 'truth_rmse_m': figures.truth}
        for sensor in figures.truth:
            print(f'{Path(bag).name:34s} {sensor:7s} {figures.consistency.get(sensor, float("nan")) * 100:15.2f} '
                  f'{figures.truth[sensor] * 100:14.2f}')
    report['settings'] = [{'values': {k: s.values[k] for k in swept}, 'consistency_m': s.consistency_all,
                           'truth_rmse_m': s.truth_all} for s in settings]
    if len(settings) > 1:
        report['picks'] = chosen
        print(f"\n{'consistency cm':>14s} {'truth RMSE cm':>14s}  settings (both sensors pooled over the drives)")
        for index in sorted(range(len(settings)), key=lambda i: settings[i].consistency_all):
            mark = ' <- truth-free pick' if index == chosen['by_consistency'] else ''
            mark += ' <- the truth\'s best' if index == chosen['by_truth'] else ''
            print(f'{settings[index].consistency_all * 100:14.2f} {settings[index].truth_all * 100:14.2f}  '
                  f'{json.dumps({k: settings[index].values[k] for k in swept})}{mark}')
        verdict = 'the same' if chosen['by_consistency'] == chosen['by_truth'] else (
            f"{chosen['truth_rmse_gap_m'] * 100:.2f} cm off the truth's best"
            + (' (within 0.1 cm)' if chosen['agree'] else ' (more than 0.1 cm)'))
        print(f'the truth-free pick against the truth\'s: {verdict}')
    if args.json:
        write_atomically(args.json, json.dumps(report, indent=2, default=float) + '\n')
    return 0 if report.get('picks', {'agree': True})['agree'] else 1


if __name__ == '__main__':
    sys.exit(main())
