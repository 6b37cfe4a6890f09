"""windrow_centerline_guidance: the guidance pipeline on simulated drives, against the truth.

Each scenario is rendered frame by frame (both sensors) and run through the detector and
the Follower with the default parameters, offline: look-ahead lateral error of the tracked
line, jitter of the look-ahead point (tracked vs each sensor's own line vs the fused line),
share of in-view frames not lost, travel from the windrow leaving the grid to 'lost', and
frames not lost without a windrow in view; and the look-ahead RMSE against its target on the
regular scenarios. ``--sensors zed`` drives a stereo-only rig.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
from typing import Any

from windrow_centerline.cli_support.cluster import CLUSTER_HELP, Runner
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation.guidance_truth import (
    DEFAULT_SET,
    LOOKAHEAD_RMSE_TARGET,
    UNTARGETED,
    bag_guidance,
    scenario_guidance,
)
from windrow_centerline.sim.scenarios import NAMES


def _run(job: tuple) -> tuple[str, dict]:
    if job[1] is None:
        return Path(job[0]).name, bag_guidance(Path(job[0]))
    return job[0], scenario_guidance(*job)


def _cm(value: float) -> str:
    return f'{value * 100:5.1f}'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='windrow_centerline_guidance', description=__doc__.split('\n')[0])
    parser.add_argument('--scenarios', nargs='+', choices=NAMES, default=list(DEFAULT_SET))
    parser.add_argument('--bags', nargs='+', default=[], metavar='BAG',
                        help='bags to run instead of the scenarios (truth where they have it; travel at vehicle_speed)')
    parser.add_argument('--seconds', type=float, default=6.0)
    parser.add_argument('--empty-metres', type=float, default=100.0,
                        help="also drive this far over the 'empty' field (0: not)")
    parser.add_argument('--rate', type=float, default=10.0, help='frames per second of each sensor')
    parser.add_argument('--seed', type=int, default=3)
    parser.add_argument('--sensors', nargs='+', choices=('ouster', 'zed'), default=['ouster', 'zed'],
                        help="the simulated rig's sensors (zed alone: a stereo-only rig, sensors: [zed])")
    parser.add_argument('--odometry', action='store_true',
                        help="feed the tractor's true speed and yaw rate as odometry (default: vehicle_speed only)")
    parser.add_argument('--cluster', help=CLUSTER_HELP)
    parser.add_argument('--json', help='also write the figures here')
    args = parser.parse_args(argv)
    if args.bags:
        jobs: list[tuple[Any, ...]] = [(bag, None, None, None, None, None) for bag in args.bags]
    else:
        sensors = tuple(dict.fromkeys(args.sensors))
        jobs = [(name, args.seconds, args.seed, args.rate, args.odometry, sensors) for name in args.scenarios]
        if args.empty_metres > 0:
            jobs.append(('empty', args.empty_metres / (10 / 3.6), args.seed, args.rate, args.odometry, sensors))
    try:
        with Runner(args.cluster) as runner:
            runner.announce()
            results = dict(runner.map(_run, [(job,) for job in jobs], 'scenario runs'))
    except (WindrowError, OSError) as err:
        return refuse('windrow_centerline_guidance', err)
    print(f"{'scenario':13s} {'look-ahead RMSE/max cm':>22s} {'fused cm':>8s} "
          f"{'jitter mm: tracked fused ouster zed':>36s} {'in view detected':>16s} {'lost after m':>12s} {'false':>5s}")
    for name, s in results.items():
        j = s['jitter']
        jitter = ' '.join(f"{j.get(k, float('nan')) * 1000:6.1f}" for k in ('tracked', 'fused', 'ouster_line', 'zed_line'))
        print(f"{name:13s} {_cm(s['lookahead_rmse']):>14s} {_cm(s['lookahead_max']):>7s} {_cm(s['fused_rmse']):>8s} "
              f"{jitter:>36s} {s['detected_share_in_view']:16.2f} {s['lost_after_m']:12.2f} "
              f"{s['not_lost_without_windrow']:5d}")
    if not args.bags:
        targeted = {name: s['lookahead_rmse'] for name, s in results.items() if name not in UNTARGETED}
        missed = {name: rmse for name, rmse in targeted.items() if not rmse <= LOOKAHEAD_RMSE_TARGET}
        print(f'look-ahead RMSE target {100 * LOOKAHEAD_RMSE_TARGET:g} cm ({" + ".join(sensors)}): met on '
              f'{len(targeted) - len(missed)} of {len(targeted)}'
              + (' (missed: ' + ', '.join(f'{n} {100 * v:.2f} cm' for n, v in missed.items()) + ')' if missed else '')
              + f"; {', '.join(n for n in results if n in UNTARGETED)} reported without a target")
    if args.json:
        with open(args.json, 'w') as out:
            json.dump(results, out, indent=2, default=float)
    return 0


if __name__ == '__main__':
    sys.exit(main())
