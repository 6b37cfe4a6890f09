"""windrow_centerline_demo: the main job, end to end, on a built-in sample slice.

Builds a short simulated bag slice (both sensors, a gently curved windrow) unless it is
there already, starts the node in its own process on loopback DDS, replays the slice
through it at the recorded rate, and prints the hardware-in-the-loop figures and the
lateral error against the ground truth; writes a PNG of one frame and of error and latency
over time. With --real DIR the real frames are packed into a slice and replayed instead.
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np

from windrow_centerline import topics
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.cli_support.ros_life import ros_session
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation.guidance_truth import lookahead_errors
from windrow_centerline.evaluation.hil import table, write_report
from windrow_centerline.evaluation.metrics import MAX_ERROR_TARGET, error_summary, lateral_errors
from windrow_centerline.evaluation.plots import demo_figure
from windrow_centerline.io.bagread import open_reader, read_paths
from windrow_centerline.io.cloud import CloudLayout, decode_xyz
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.params import SPECS
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros_tools.bag_replay import Recorder, ReplayOptions, replays_through_node, sensor_topics
from windrow_centerline.ros_tools.node_harness import NodeProcess
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.slices import write_real_slice, write_scenario_slice

PROG = 'windrow_centerline_demo'

SAMPLE: dict[str, Any] = {'scenario': 'curve', 'seconds': 4.0, 'seed': 7}
# Exit status 1 when the run misses these (sanity of the whole chain, not the accuracy targets).
MAX_RMSE = 0.10


def ensure_slice(out: Path, real: Path | None) -> tuple[Path, Path]:
    """(bag, urdf) of the slice to replay; built when missing."""
    if real is not None:
        bag = out / 'real_frames_slice'
        if not bag.exists():
            print(f'packing the real frames of {real} into {bag} ...')
            write_real_slice(bag, real, 2.0, 'mcap')
        return bag, real / 'vario700_sensorrig_msa.urdf'
    bag = out / f"sample_{SAMPLE['scenario']}_{SAMPLE['seconds']:g}s_seed{SAMPLE['seed']}"
    if not bag.exists():
        started = time.perf_counter()
        print(f'building the sample slice {bag} (a {SAMPLE["seconds"]:g} s drive along a curving windrow) ...')
        write_scenario_slice(bag, build(SAMPLE['scenario'], SAMPLE['seconds'], SAMPLE['seed']), SAMPLE['seed'],
                             'mcap')
        print(f'  done in {time.perf_counter() - started:.0f} s')
    return bag, config_file(DEFAULT_URDF)


def one_frame_cloud(bag: Path, urdf: Path, stamp_near: float) -> np.ndarray:
    """The Ouster cloud nearest ``stamp_near`` in the vehicle frame (for the figure)."""
    with open_reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == topics.OUSTER_TOPIC]
        best = None
        for connection, _, raw in reader.messages(connections=connections):
            message: Any = reader.deserialize(raw, connection.msgtype)  # rosbags types it as object
            stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
            if best is None or abs(stamp - stamp_near) < abs(best[0] - stamp_near):
                best = (stamp, message)
    if best is None:
        return np.empty((0, 3))
    message = best[1]
    points = decode_xyz(CloudLayout.from_msg(message), message.data)
    return load_urdf(urdf).transform('base_link', message.header.frame_id).apply(points)


def guidance_figures(recorder: Recorder, truths: dict) -> dict:
    """Look-ahead lateral error of the guidance the node published, per cloud with a truth."""
    lookahead = SPECS['lookahead_distance'].default
    answered = {s for t in recorder.times.values() for s in t.answered}
    published = [s for s in recorder.guidance if s in answered]
    errors = lookahead_errors({s: g[0] for s, g in recorder.guidance.items()}, truths, lookahead, published)
    if errors.size == 0:
        return {}
    return {'lookahead_m': lookahead, 'frames': int(errors.size), 'rmse': float(np.sqrt(np.mean(errors**2))),
            'max': float(np.max(np.abs(errors))), 'share': len(published) / max(1, len(answered)),
            'states': ' -> '.join(recorder.states)}


def replay_sample(bag: Path, urdf: Path, out: Path) -> tuple[dict, Recorder] | None:
    """The node in its own process on loopback DDS, the slice replayed through it at 1x after a 1 s
    warm-up: (HIL report, recorder), or None when the node stopped (its log printed)."""
    print(f'node starting (log: {out / NodeProcess.LOG_NAME}); replaying {bag} at 1x ...')
    with ros_session():
        (replayed,) = replays_through_node([bag], ['-p', f'urdf_file:={urdf}'], sensor_topics([]), out,
                                           ReplayOptions(rate=1.0, warmup=1.0))  # to its end: the node stopped
    if not replayed.node_running:
        print('the node stopped:\n' + replayed.node_log, file=sys.stderr)
        return None
    return replayed.report, replayed.recorder


def recorded_accuracy(recorder: Recorder, truths: dict) -> tuple[dict, dict, dict, float]:
    """Per sensor the error_summary of the lines the node published against the truth, the mean
    error and the latency over time (s since the first cloud sent), and that first time."""
    accuracy, errors_over_time, latency_over_time = {}, {}, {}
    start = min((min(t.sent) for t in recorder.times.values() if t.sent), default=0.0)
    for sensor, times in recorder.times.items():
        stamps = sorted(s for s in times.sent if s in times.answered)
        latency_over_time[sensor] = (np.array(stamps) - start,
                                     np.array([(times.answered[s] - times.sent[s]) * 1e3 for s in stamps]))
        if truths:
            per_frame = [lateral_errors(times.lines[s], truths[s]) for s in stamps if s in truths]
            accuracy[sensor] = error_summary(per_frame, len(times.sent))
            errors_over_time[sensor] = (np.array(stamps) - start,
                                        np.array([np.nanmean(e) if np.isfinite(e).any() else np.nan for e in per_frame]))
    return accuracy, errors_over_time, latency_over_time, start


def print_accuracy(accuracy: dict) -> None:
    print('\nlateral error against the ground truth, rows 4-10 m ahead:')
    over_label = f'over {MAX_ERROR_TARGET * 100:g} cm'
    print(f"{'sensor':10s} {'RMSE cm':>8s} {'p95 cm':>8s} {'max cm':>8s} {over_label:>10s} {'bias cm':>8s} "
          f"{'frames with a line':>19s}")
    for sensor, row in accuracy.items():
        over = f"{row['over_bound']}/{row['points']}"
        print(f"{sensor:10s} {row['rmse'] * 100:8.2f} {row['p95'] * 100:8.2f} {row['max'] * 100:8.2f} {over:>10s} "
              f"{row['bias'] * 100:8.2f} {row['frames_with_line'] * 100:18.0f}%")


def print_guidance(guidance: dict) -> None:
    print(f"\nguidance (the node's ~/guidance, {guidance['lookahead_m']:g} m ahead, against the truth): "
          f"lateral error RMSE {guidance['rmse'] * 100:.2f} cm, max {guidance['max'] * 100:.2f} cm over "
          f"{guidance['frames']} clouds; published on "
          f"{guidance['share'] * 100:.0f}% of the clouds; state {guidance['states']} (the first detection is the "
          "warm-up's, stamped an hour earlier, so the timed replay starts lost; lost when the replay ends)")


def draw(figure: Path, bag: Path, urdf: Path, recorder: Recorder, truths: dict, errors_over_time: dict,
         latency_over_time: dict, start: float) -> None:
    """One frame from the middle of the replay with each sensor's line, and error and latency over time."""
    ouster = recorder.times.get('ouster')
    middle = sorted(ouster.answered)[len(ouster.answered) // 2] if ouster and ouster.answered else start
    lines = {sensor: times.lines[min(times.lines, key=lambda s: abs(s - middle))]
             for sensor, times in recorder.times.items() if times.lines}
    demo_figure(figure, one_frame_cloud(bag, urdf, middle), lines, truths.get(middle), errors_over_time,
                latency_over_time, f'{bag.name}: lateral error and latency')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('--out', type=Path, default=Path('out'), help='folder for the slice, report and PNG')
    parser.add_argument('--real', type=Path, metavar='DIR', help='replay the real frames of DIR instead')
    args = parser.parse_args(argv)
    try:
        bag, urdf = ensure_slice(args.out, args.real)
    except (WindrowError, OSError) as err:
        return refuse(PROG, err)
    replayed = replay_sample(bag, urdf, args.out)
    if replayed is None:
        return 1
    report, recorder = replayed
    print('\nhardware-in-the-loop (after a 1 s warm-up that is not counted):')
    print(table(report))
    ok = all(row['dropped'] == 0 and row['frames_in'] > 0 for row in report.values())
    with open_reader(bag) as reader:
        truths = read_paths(reader, topics.TRUTH)
    accuracy, errors_over_time, latency_over_time, start = recorded_accuracy(recorder, truths)
    if accuracy:
        print_accuracy(accuracy)
        ok &= all(row['rmse'] < MAX_RMSE for row in accuracy.values())
    guidance = guidance_figures(recorder, truths)
    if guidance:
        print_guidance(guidance)
        ok &= guidance['rmse'] < MAX_RMSE
    write_report(report, args.out / 'demo_report.json', args.out / 'demo_report.csv',
                 {'bag': str(bag), 'accuracy': accuracy, 'guidance': guidance})
    figure = args.out / 'demo.png'
    draw(figure, bag, urdf, recorder, truths, errors_over_time, latency_over_time, start)
    print(f'\nfigure: {figure}   report: {args.out / "demo_report.json"}, {args.out / "demo_report.csv"}')
    print('OK' if ok else 'FAILED: frames dropped or the centerline is far off (see above)')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
