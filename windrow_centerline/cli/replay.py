"""windrow_centerline_replay: publish a bag's clouds with their recorded timing; with --hil, time
the running node's answers (see windrow_centerline.ros_tools.bag_replay)."""

from __future__ import annotations

import argparse
from dataclasses import replace
import functools
import json
from pathlib import Path
import sys
import threading
from typing import Any

from windrow_centerline import topics
from windrow_centerline.cli_support.ros_life import run_ros_tool
from windrow_centerline.evaluation.core_time import core_times
from windrow_centerline.evaluation.hil import add_core_ratios, table, write_report
from windrow_centerline.io.files import write_atomically
from windrow_centerline.ros_tools.bag_replay import ReplayOptions, replay, run_hil, sensor_topics
from windrow_centerline.settings import DetectorSettings

PROG = 'windrow_centerline_replay'


def sweep_rates(args: argparse.Namespace, options: ReplayOptions, stop: threading.Event) -> int:
    results: dict[float, dict[str, Any]] = {}
    for rate in args.rates:
        report, recorder = run_hil(args.bag, replace(options, rate=rate), sensor_topics(args.sensor), args.node_name, stop)
        recorder.close()
        results[rate] = report
        dropped = sum(row['dropped'] for row in report.values())
        worst = max(row['latency_ms']['p99'] for row in report.values())
        first: dict[str, Any] = next(iter(report.values()), {})
        cpu = first.get('node_cpu_percent', float('nan'))
        print(f'rate {rate:5.1f}x: dropped {dropped:4d}, worst p99 latency {worst:7.2f} ms, node CPU {cpu:5.1f} % of a core')
    best = None  # the highest rate up to which no rate tried dropped a frame
    for rate in sorted(results):
        if any(row['dropped'] for row in results[rate].values()):
            break
        best = rate
    print(f'highest rate with no drops (at it and every lower rate tried): {best:g}x' if best is not None
          else f'frames dropped already at {min(results):g}x')
    if args.json:
        write_atomically(args.json, json.dumps({'bag': str(args.bag), 'highest_rate_without_drops': best,
                                                'rates': {f'{r:g}': rep for r, rep in results.items()}}, indent=2))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('bag', type=Path, help='rosbag2 folder (db3 or mcap)')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor; 0 = as fast as the node keeps up')
    parser.add_argument('--loop', action='store_true', help='repeat until interrupted')
    parser.add_argument('--passes', type=int, default=1, help='repeat this many times (default 1)')
    parser.add_argument('--topics', nargs='+', help='cloud topics to publish (default: all PointCloud2 topics)')
    parser.add_argument('--start', type=float, default=0.0, help='seconds from the bag start')
    parser.add_argument('--duration', type=float, help='seconds to play')
    parser.add_argument('--clock', action='store_true', help='publish /clock from the recording time (use_sim_time)')
    parser.add_argument('--keep-stamps', action='store_true', help='do not shift stamps forward on later passes')
    parser.add_argument('--hil', action='store_true', help="time the running node's answers")
    parser.add_argument('--rates', type=lambda text: [float(v) for v in text.split(',')], metavar='R1,R2,...',
                        help='HIL at each rate in turn; reports the highest at which no frame was dropped')
    parser.add_argument('--sensor', action='append', default=[], metavar='NAME=TOPIC',
                        help='node sensor NAME listens on TOPIC (defaults: ouster, zed)')
    parser.add_argument('--node-name', default=topics.NODE_NAME)
    parser.add_argument('--json', type=Path, help='HIL report as JSON')
    parser.add_argument('--csv', type=Path, help='HIL report as CSV')
    parser.add_argument('--warmup', type=float, default=None,
                        help='seconds of the bag played first and not timed (default: 1 with --hil, else 0)')
    parser.add_argument('--no-progress', action='store_true')
    parser.add_argument('--no-core', action='store_true',
                        help="with --hil, leave out timing the core on the bag's clouds (default settings) "
                             'for the callback/core ratio')
    args = parser.parse_args(argv)
    if args.rate < 0:
        parser.error('--rate must be >= 0')
    options = ReplayOptions(rate=args.rate, loop=0 if args.loop else max(1, args.passes),
                            topics=tuple(args.topics) if args.topics else None, start=args.start,
                            duration=args.duration, clock=args.clock, keep_stamps=args.keep_stamps,
                            progress=not args.no_progress,
                            warmup=args.warmup if args.warmup is not None else (1.0 if args.hil or args.rates or args.rate == 0 else 0.0))
    return run_ros_tool(PROG, functools.partial(play, args, options))


def play(args: argparse.Namespace, options: ReplayOptions) -> int:
    """The replay the arguments ask for: plain, timed (--hil, rate 0) or swept over --rates."""
    stop = threading.Event()
    try:
        if args.rates:
            return sweep_rates(args, options, stop)
        if args.hil or args.rate == 0:
            report, recorder = run_hil(args.bag, options, sensor_topics(args.sensor), args.node_name, stop)
            recorder.close()
            if args.hil and not args.no_core:
                core = core_times(args.bag, None, DetectorSettings(), list(report))
                add_core_ratios(report, core.back_to_back_ms, core.paced_ms)
            print(table(report))
            write_report(report, args.json, args.csv, {'bag': str(args.bag), 'rate': args.rate})
        else:
            result = replay(args.bag, options, None, stop)
            print(f"published {sum(result['published'].values())} clouds in {result['seconds']:.2f} s")
        return 0
    except KeyboardInterrupt:
        stop.set()  # the reader thread ends with it
        raise

if __name__ == '__main__':
    sys.exit(main())
