"""windrow_centerline_accuracy: lateral error of detector settings on the simulated scenario set.

Renders each scenario's frames once (both sensors) and scores every settings against the
ground truth over the rows 4-10 m ahead: RMSE, p95, max, bias per sensor.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
import json
import sys

import numpy as np

from windrow_centerline.evaluation import scenario_errors
from windrow_centerline.params import DetectorSettings
from windrow_centerline.sim.scenarios import NAMES, build

PAPER = DetectorSettings.paper()
IMPROVED = DetectorSettings()  # the defaults: quadratic fit, grid_slope ground
CANDIDATES = {'paper': PAPER, 'row_line': DetectorSettings(ground_model='row_line'), 'default': IMPROVED}
DEFAULT_SET = ('straight', 'offset', 'yawed', 'curve', 'irregular', 'slope')


def _one(job: tuple[str, float, int, int]) -> tuple[str, list]:
    name, seconds, seed, frames = job
    return name, scenario_errors(build(name, seconds, seed), list(CANDIDATES.values()),
                                 np.linspace(0, seconds, frames), seed)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='windrow_centerline_accuracy', description=__doc__.split('\n')[0])
    parser.add_argument('--scenarios', nargs='+', choices=NAMES, default=list(DEFAULT_SET))
    parser.add_argument('--seconds', type=float, default=6.0)
    parser.add_argument('--frames', type=int, default=10, help='frames per scenario and sensor')
    parser.add_argument('--seed', type=int, default=3)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--json', help='also write the figures here')
    args = parser.parse_args(argv)
    jobs = [(name, args.seconds, args.seed, args.frames) for name in args.scenarios]
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        results = dict(pool.map(_one, jobs))
    print(f"{'scenario':11s} {'settings':9s} {'Ouster RMSE/p95/max cm':>24s} {'ZED RMSE/p95/max cm':>22s}")
    for name in args.scenarios:
        for label, summary in zip(CANDIDATES, results[name]):
            cells = [f"{summary[s]['rmse'] * 100:5.1f} {summary[s]['p95'] * 100:5.1f} {summary[s]['max'] * 100:5.1f}"
                     for s in ('ouster', 'zed')]
            print(f'{name:11s} {label:9s} {cells[0]:>24s} {cells[1]:>22s}')
    if args.json:
        with open(args.json, 'w') as out:
            json.dump({name: dict(zip(CANDIDATES, rows)) for name, rows in results.items()}, out, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
