"""windrow_centerline_make_slice: simulate a scenario and write it as a bag slice with ground truth."""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

from windrow_centerline.cli_support.arguments import add_irregularity_arguments, irregularity_text
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.sim.scenarios import DESCRIPTIONS, NAMES, build
from windrow_centerline.sim.slices import SliceOptions, write_scenario_slice


def _progress(done: int, total: int) -> None:
    if done == total or done % 10 == 0:
        print(f'\r  frame {done} of {total}', end='\n' if done == total else '', file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='windrow_centerline_make_slice',
        description='Simulate a scenario and write it as a ROS 2 bag like the windrow dataset\'s, '
                    'with ground truth on /ground_truth/centerline.',
        epilog='scenarios: ' + '; '.join(f'{k}: {v}' for k, v in DESCRIPTIONS.items()))
    parser.add_argument('output', type=Path, help='bag folder to create (must not exist)')
    parser.add_argument('--scenario', choices=NAMES, default='straight')
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--format', choices=('db3', 'mcap'), default='mcap')
    parser.add_argument('--speed-kmh', type=float, help='tractor speed (default: the scenario\'s, 8-10 km/h)')
    parser.add_argument('--urdf', type=Path, help='rig URDF (default: the packaged Vario 700 rig)')
    parser.add_argument('--ouster-columns', type=int, choices=(512, 1024, 2048), default=1024)
    parser.add_argument('--ouster-rate', type=float, default=18.3, help='Hz (the driver offers 10 or 20; the dataset 18.3)')
    parser.add_argument('--ouster-sensor-clock', type=float, metavar='OFFSET',
                        help='stamp Ouster clouds from the sensor clock: ROS time minus OFFSET seconds')
    parser.add_argument('--sensor-off', action='append', default=[], metavar='SENSOR=SECONDS',
                        help='the sensor (ouster or zed) stops sending this far into the slice (a dropout)')
    parser.add_argument('--raw-zed', action='store_true',
                        help="the ZED's cloud as its wrapper sends it: about 230k points with a worn lens's artifacts "
                             "(for the node's zed.filter), not the dataset's filtered 66k")
    add_irregularity_arguments(parser)
    parser.add_argument('--workers', type=int, default=2)
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error('--seconds must be positive')
    sensor_off = []
    for item in args.sensor_off:
        sensor, _, seconds = item.partition('=')
        try:
            sensor_off.append((sensor, float(seconds)))
        except ValueError:
            parser.error(f'--sensor-off {item}: give SENSOR=SECONDS, e.g. zed=2.5')
        if sensor not in ('ouster', 'zed'):
            parser.error(f'--sensor-off {item}: the sensor is ouster or zed')
    options = SliceOptions(ouster_columns=args.ouster_columns, ouster_rate=args.ouster_rate,
                           sensor_clock_offset=args.ouster_sensor_clock, workers=args.workers,
                           sensor_off=tuple(sensor_off), raw_zed=args.raw_zed)
    started = time.perf_counter()
    try:
        scenario = build(args.scenario, args.seconds, args.seed, args.speed_kmh, args.meander, args.section)
        summary = write_scenario_slice(args.output, scenario, args.seed,
                                       args.format, args.urdf, options, progress=_progress)
    except (WindrowError, OSError, ValueError) as err:
        return refuse('windrow_centerline_make_slice', err)
    shape = irregularity_text(args.meander, args.section)
    print(f"wrote {summary['path']}: {args.scenario}{shape}, {args.seconds:g} s, {summary['frames']['ouster']} Ouster "
          f"and "
          f"{summary['frames']['zed']} ZED clouds, in {time.perf_counter() - started:.1f} s")
    return 0


if __name__ == '__main__':
    sys.exit(main())
