"""windrow_centerline_steering: the steering laws compared on where the tractor goes.

Each row drives the S-curves (30 m radius, the hay meandering about 2 cm) on the true windrow's
rows with a LiDAR's row noise, through the follower and the steering law the node runs, the
tractor moved by a steering actuator (a first-order lag, a rate limit); the tractor's base_link
cross-track from the windrow, once settled (after the drive's first 5 s), is the figure. The
rendered sensors in closed loop: windrow_centerline_drives.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

from windrow_centerline.cli_support.cluster import CLUSTER_HELP, Runner
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation.steering_truth import LAW_ROWS, law_figures
from windrow_centerline.io.files import write_atomically

ROW_NAMES = tuple(row.name for row in LAW_ROWS)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='windrow_centerline_steering', description=__doc__.split('\n')[0])
    parser.add_argument('--rows', nargs='+', choices=ROW_NAMES, metavar='ROW',
                        help=f"the rows (default: all): {', '.join(repr(n) for n in ROW_NAMES)}")
    parser.add_argument('--seconds', type=float, default=25.0, help='of each drive at 10 km/h (scaled to its speed)')
    parser.add_argument('--cluster', help=CLUSTER_HELP)
    parser.add_argument('--json', type=Path, help="also write each row's figures here")
    args = parser.parse_args(argv)
    rows = [row for row in LAW_ROWS if args.rows is None or row.name in args.rows]
    try:
        with Runner(args.cluster) as runner:
            runner.announce()
            figures = runner.map(law_figures, [(row, args.seconds) for row in rows], 'laws')
    except (WindrowError, OSError) as err:
        return refuse('windrow_centerline_steering', err)
    print('| law | tractor RMSE cm | p95 cm | max cm |\n|---|---|---|---|')
    for row, got in zip(rows, figures):
        print(f'| {row.name} | {got.rmse * 100:.2f} | {got.p95 * 100:.2f} | {got.max * 100:.2f} |')
    if args.json:
        write_atomically(args.json, json.dumps({row.name: vars(got) for row, got in zip(rows, figures)},
                                               indent=2, default=float) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
