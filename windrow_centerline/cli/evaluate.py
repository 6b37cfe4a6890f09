"""windrow_centerline_eval: reproduce the paper's Section 4.2 on bags, measure accuracy, tune.

  windrow_centerline_eval BAG... [--params YAML] [--set NAME=VALUE ...] [--score paper|analyzer]
                          [--json F] [--csv F] [--plots DIR] [--sweep NAME=V1,V2 ...] [--best-params YAML]
                          [--cluster local[:N]|tcp://HOST:PORT|none] [--chunk SECONDS]

Reads the bags directly (no DDS), runs the node's core with the node's parameters, pairs
Ouster and ZED frames by recording time (nearest, at most 50 ms apart) and reports the
agreement score; where a bag carries ground truth, the lateral error against it. Each cloud
is read once and every setting of a sweep run on it; the bags go in time chunks to the
cluster's workers. A sweep ranks by ground-truth RMSE (else by agreement) and writes the
best as a params file for the node.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
from pathlib import Path
import sys

from windrow_centerline import params
from windrow_centerline.cli_support.arguments import sweep_combinations, values_from
from windrow_centerline.cli_support.cluster import CLUSTER_HELP, Progress, Runner
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import SettingsError, WindrowError
from windrow_centerline.evaluation.bags import SCORES, rank, write_results_bag
from windrow_centerline.evaluation.metrics import MAX_ERROR_TARGET
from windrow_centerline.evaluation.plots import evaluation_figures
from windrow_centerline.evaluation.sweep import CHUNK_SECONDS, bag_summaries, combine, evaluate_chunk, plan_chunks
from windrow_centerline.io.files import write_atomically


def print_summary(result: dict) -> None:
    agreement = result['agreement']
    print(f"\n{result['bag']}")
    print(f"  agreement ({agreement['score']} score) over {agreement['frames']} frame pairs: "
          f"{agreement['mean']:.3f} +- {agreement['std']:.3f}, median {agreement['median']:.3f}, "
          f"min {agreement['min']:.3f}, max {agreement['max']:.3f}")
    for band, stats in agreement['bands'].items():
        print(f'    {band}: {stats["mean"]:.3f} +- {stats["std"]:.3f}')
    for sensor, row in agreement['lateral_position'].items():
        print(f"  {sensor} lateral position {row['mean'] * 100:+.1f} +- {row['std'] * 100:.1f} cm")
    for sensor, row in agreement['rows'].items():
        share = row['rows_in_shadow'] / row['rows'] if row['rows'] else 0.0
        print(f"  {sensor}: a line in {row['frames_with_line']} of {row['frames']} clouds, {row['rows']} rows, "
              f"{row['rows_in_shadow']} of them in shadow ({share * 100:.1f} %)")
    for sensor, row in result['section'].items():
        low, high = row['crest_variation_p10_p90']
        print(f"  {sensor} windrow crest {row['crest_height']:.2f} m high, "
              f"varying {row['crest_variation'] * 100:.1f} % along the row "
              f"(median of {row['frames']} frames, p10-p90 {low * 100:.1f}-{high * 100:.1f} %)")
    for label in ('worst', 'best'):
        frames = ', '.join(f"{f['score']:.3f} at {f['time']:.2f} s" for f in agreement[label])
        print(f'  {label} 3: {frames}')
    for sensor, row in result['truth'].items():
        bands = '  '.join(f"{b} {r['rmse'] * 100:.1f}" for b, r in row['bands'].items())
        print(f"  {sensor} vs ground truth: RMSE {row['rmse'] * 100:.2f} cm, p95 {row['p95'] * 100:.2f} cm, "
              f"p99 {row['p99'] * 100:.2f} cm, max {row['max'] * 100:.2f} cm "
              f"({row['over_bound']} of {row['points']} points over {row['bound'] * 100:g} cm), "
              f"bias {row['bias'] * 100:+.2f} cm, "
              f"frames with a line {row['frames_with_line'] * 100:.0f}%  ({bands})")


def _sensor_cell(per_sensor: dict, sensor: str, key: str) -> str:
    """One per-sensor figure for the CSV (ground truth, section): counts as integers, metres and
    shares to 4 decimals, '' where the sensor has none."""
    if sensor not in per_sensor:
        return ''
    value = per_sensor[sensor][key]
    return str(value) if isinstance(value, int) else f'{value:.4f}'


def csv_rows(results: list[dict]) -> str:
    out = io.StringIO()
    writer = csv.writer(out)
    sensors = ('ouster', 'zed')
    bound_cm = f'{MAX_ERROR_TARGET * 100:g}'
    # the tail columns come after the RMSEs, so scripts reading the older columns by position still work
    tail = [(s, key) for s in sensors for key in ('p99', 'max', 'over_bound', 'points')]
    tail_names = {'p99': 'p99_m', 'max': 'max_m', 'over_bound': f'points_over_{bound_cm}cm', 'points': 'points'}
    writer.writerow(['bag', 'settings', 'pairs', 'score_mean', 'score_std', 'score_median', 'score_min', 'score_max',
                     *(f'{s}_rmse_m' for s in sensors), *(f'{s}_{tail_names[key]}' for s, key in tail),
                     *(f'{s}_{key}' for s in sensors for key in ('rows', 'rows_in_shadow')),
                     *(f'{s}_{key}' for s in sensors for key in ('crest_m', 'crest_variation'))])
    for result in results:
        a, truth = result['agreement'], result['truth']
        writer.writerow([result['bag'], json.dumps(result['values'], sort_keys=True), a['frames'],
                         *(f"{a[k]:.4f}" for k in ('mean', 'std', 'median', 'min', 'max')),
                         *(_sensor_cell(truth, s, 'rmse') for s in sensors),
                         *(_sensor_cell(truth, s, key) for s, key in tail),
                         *(a['rows'].get(s, {}).get(key, 0) for s in sensors for key in ('rows', 'rows_in_shadow')),
                         *(_sensor_cell(result['section'], s, key) for s in sensors
                           for key in ('crest_height', 'crest_variation'))])
    return out.getvalue()


def parser_of() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='windrow_centerline_eval', description=__doc__.split('\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument('bags', nargs='+', type=Path)
    parser.add_argument('--params', type=Path, help='node params file (YAML) to take the detector settings from')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='override one parameter (a string array: items joined by +)')
    parser.add_argument('--sweep', nargs='+', default=[], metavar='NAME=V1,V2', help='values to try (all combinations)')
    parser.add_argument('--score', choices=SCORES, default='paper',
                        help="paper: 1 - |mean lateral offset|; analyzer: 1 - mean ZED-to-nearest-Ouster distance")
    parser.add_argument('--urdf', type=Path, help="rig URDF (default: the bag's /robot_description, else packaged)")
    parser.add_argument('--cluster', help=CLUSTER_HELP)
    parser.add_argument('--chunk', type=float, metavar='SECONDS',
                        help=f'recording time per job, so a long bag spreads over the workers (default {CHUNK_SECONDS:g}, '
                             'shorter where a bag would not give each worker two; 0: a bag a job)')
    parser.add_argument('--json', type=Path)
    parser.add_argument('--csv', type=Path)
    parser.add_argument('--plots', type=Path, metavar='DIR', help='PNGs: score over time, best/worst overlays, histogram')
    parser.add_argument('--best-params', type=Path, metavar='YAML', help='with --sweep: write the best as a params file')
    parser.add_argument('--out', type=Path, metavar='BAG',
                        help='write the clouds, centerlines, markers and scores as a bag (one input bag, no sweep)')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser_of().parse_args(argv)
    try:
        swept, combos = sweep_combinations(values_from(args.params, args.set), args.sweep)
        if args.out is not None and (len(args.bags) > 1 or swept):
            raise SettingsError('--out takes one bag and no --sweep')
        missing = [str(b) for b in args.bags if not b.exists()]
        if missing:
            raise WindrowError(f"bag {', '.join(missing)} does not exist")
    except WindrowError as err:
        return refuse('windrow_centerline_eval', err)
    try:
        with Runner(args.cluster) as runner:
            results, failed = evaluate(runner, args, combos)
    except WindrowError as err:
        return refuse('windrow_centerline_eval', err)
    for bag, reason in failed.items():
        print(f'windrow_centerline_eval: {bag} left out: {reason}', file=sys.stderr)
    if not results:
        return refuse('windrow_centerline_eval', 'no bag could be evaluated')
    print_results(results, combos, swept, args.best_params)
    written = write_outputs(args, results)
    if written is not None:
        return written
    return 2 if failed else 0


def print_results(results: list[dict], combos: list[dict], swept: list[str], best_params: Path | None) -> None:
    """One setting: each bag's summary; a sweep: the settings ranked, the best (written as a params file)."""
    if len(combos) == 1:
        for result in results:
            print_summary(result)
    else:
        ranking = rank(results, combos)
        print(f"\n{'rank':>4s}  {'ground-truth RMSE cm':>20s}  {'agreement':>9s}  settings")
        for place, (_, rmse, score, values) in enumerate(ranking, 1):
            print(f'{place:4d}  {rmse * 100:20.2f}  {score:9.3f}  {json.dumps({k: values[k] for k in swept})}')
        best = ranking[0][3]
        print(f'best: {json.dumps(best, sort_keys=True)}')
        if best_params:
            write_atomically(best_params, params.params_yaml(best))
            print(f'wrote {best_params} (use it with --ros-args --params-file)')


def write_outputs(args: argparse.Namespace, results: list[dict]) -> int | None:
    """The JSON, CSV, results bag and plots asked for; the exit code when one could not be written."""
    if args.json:
        write_atomically(args.json, json.dumps([{k: v for k, v in r.items() if k != 'lines'} for r in results],
                                               indent=2, default=float) + '\n')
    if args.csv:
        write_atomically(args.csv, csv_rows(results))
    if args.out is not None:
        # results.mcap / results.db3 name the storage; the bag is the folder of that stem
        fmt = 'db3' if args.out.suffix == '.db3' else 'mcap'
        folder = args.out.with_suffix('') if args.out.suffix in ('.mcap', '.db3') else args.out
        try:
            count = write_results_bag(folder, args.bags[0], results[0]['lines'], args.score, fmt, args.urdf)
        except WindrowError as err:
            return refuse('windrow_centerline_eval', err)
        print(f'wrote the bag {folder} ({folder.name}.{fmt}: the clouds and {count} result messages)')
    if args.plots:
        for result in results[:len(args.bags)]:
            evaluation_figures(args.plots / Path(result['bag']).name, result)
        print(f'plots in {args.plots}')
    return None


def evaluate(runner: Runner, args: argparse.Namespace, combos: list[dict]) -> tuple[list[dict], dict[str, str]]:
    """Every bag's chunks through every setting on the runner: the results (settings outer, bags
    inner) and, per bag that could not be read, why."""
    runner.announce()
    failed: dict[str, str] = {}
    chunks = []
    planned = [(bag, runner.submit(plan_chunks, str(bag), args.chunk, runner.workers)) for bag in args.bags]
    for bag, future in planned:  # planned on a worker: a bag it cannot read says so here
        try:
            chunks.extend(future.result())
        except WindrowError as err:
            failed[str(bag)] = str(err)
    urdf = str(args.urdf) if args.urdf else None
    keep_lines = bool(args.plots or args.out)  # only these draw or write the lines themselves
    jobs = {runner.submit(evaluate_chunk, chunk, combos, urdf, args.score, keep_lines): chunk for chunk in chunks}
    progress = Progress(sum(chunk.clouds for chunk in chunks), 'clouds')
    done = []
    for future in runner.as_completed(jobs):
        chunk = jobs[future]
        try:
            result = future.result()
        except Exception as err:  # noqa: BLE001 - a bag that fails leaves the others' results
            failed.setdefault(chunk.bag, f'{type(err).__name__}: {err}' if not isinstance(err, WindrowError) else str(err))
            progress.advance(chunk.clouds)
            continue
        done.append(result)
        progress.advance(result.clouds)
    progress.finish()
    if done:
        print(f'  peak memory per worker: {max(r.peak_memory_mb for r in done):.0f} MB', file=sys.stderr)
    by_bag = combine([r for r in done if r.chunk.bag not in failed], len(combos))
    per_bag = {bag: bag_summaries(results, combos, args.score) for bag, results in by_bag.items()}
    return [per_bag[str(bag)][index] for index in range(len(combos)) for bag in args.bags if str(bag) in per_bag], failed


if __name__ == '__main__':
    sys.exit(main())
