"""windrow_centerline_soak: replay a slice in a loop at 1x for a long time and watch the node.

Starts the node in its own process, loops the slice through it (stamps shifted forward each
pass, so time runs on), samples the node's resident memory every 10 s, and reports per minute
the latency p99 and the frames dropped; at the end: memory growth after the warm-up minutes,
p99 of the first and last minute, drops in all. JSON with every sample.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import functools
import json
from pathlib import Path
import sys
import threading
import time

import numpy as np

from windrow_centerline.cli_support.ros_life import run_ros_tool
from windrow_centerline.io.files import write_atomically
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.dds import loopback_environment
from windrow_centerline.ros_tools.bag_replay import Recorder, ReplayOptions, replay, sensor_topics
from windrow_centerline.ros_tools.node_harness import NodeProcess

PROG = 'windrow_centerline_soak'


def resident_kib(pid: int) -> int:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1])
    return 0


def per_minute(recorder: Recorder, start: float) -> list[dict]:
    """Latency p99 and drops of the clouds sent in each minute since ``start``."""
    minutes: dict[int, dict] = {}
    for times in recorder.times.values():
        for stamp, sent in list(times.sent.items()):
            bucket = minutes.setdefault(int((sent - start) // 60), {'latency': [], 'sent': 0, 'dropped': 0})
            bucket['sent'] += 1
            answered = times.answered.get(stamp)
            if answered is None:
                bucket['dropped'] += 1
            else:
                bucket['latency'].append((answered - sent) * 1e3)
    return [{'minute': m, 'sent': b['sent'], 'dropped': b['dropped'],
             'latency_p99_ms': float(np.percentile(b['latency'], 99)) if b['latency'] else float('nan'),
             'latency_p50_ms': float(np.percentile(b['latency'], 50)) if b['latency'] else float('nan')}
            for m, b in sorted(minutes.items())]


@dataclass(frozen=True)
class Soaked:
    """What a soak saw: the node's memory over time, the clouds per minute, the node at the end."""

    memory: list[tuple[float, int]]  # (seconds since the start, resident KiB)
    minutes: list[dict]
    running: bool


def loop_through_node(bag: Path, urdf: Path, minutes: float, log_dir: Path) -> Soaked:
    """The node in its own process, ``bag`` looped through it at 1x for ``minutes`` (or until
    Ctrl-C), its resident memory sampled every 10 s."""
    memory: list[tuple[float, int]] = []
    stop = threading.Event()
    log_dir.mkdir(parents=True, exist_ok=True)
    with NodeProcess(['-p', f'urdf_file:={urdf}'], env=loopback_environment(), log_dir=log_dir) as node:
        time.sleep(2.0)
        recorder = Recorder(sensor_topics([]))
        start = time.perf_counter()

        def watch() -> None:
            while not stop.wait(10.0):
                memory.append((time.perf_counter() - start, resident_kib(node.pid)))
                if time.perf_counter() - start >= minutes * 60:
                    stop.set()
        watcher = threading.Thread(target=watch, daemon=True)
        watcher.start()
        try:
            replay(bag, ReplayOptions(rate=1.0, loop=0, progress=False, warmup=1.0), recorder, stop)
        except KeyboardInterrupt:
            stop.set()  # a soak cut short still reports what it saw
        per_minute_figures = per_minute(recorder, start)
        recorder.close()
        return Soaked(memory, per_minute_figures, node.running())


def soak(args: argparse.Namespace) -> int:
    soaked = loop_through_node(args.bag, args.urdf or config_file(DEFAULT_URDF), args.minutes, args.json.parent)
    memory, minutes, running = soaked.memory, soaked.minutes, soaked.running
    after_warmup = [kib for t, kib in memory if t >= args.warmup_minutes * 60]
    growth = (after_warmup[-1] / after_warmup[0] - 1.0) if len(after_warmup) >= 2 else float('nan')
    full = [m for m in minutes if m['sent'] > 0]
    summary = {
        'minutes': args.minutes, 'node_running_at_end': running,
        'frames_sent': sum(m['sent'] for m in full), 'frames_dropped': sum(m['dropped'] for m in full),
        'memory_kib_after_warmup_first_last': [after_warmup[0], after_warmup[-1]] if after_warmup else None,
        'memory_growth_after_warmup': growth,
        'latency_p99_first_minute_ms': full[0]['latency_p99_ms'] if full else float('nan'),
        'latency_p99_last_minute_ms': full[-2]['latency_p99_ms'] if len(full) > 1 else float('nan'),
        'per_minute': minutes, 'memory_samples': memory,
    }
    write_atomically(args.json, json.dumps(summary, indent=2) + '\n')
    print(f"soak {args.minutes:g} min: {summary['frames_sent']} frames, {summary['frames_dropped']} dropped; "
          f"node memory after warm-up {growth * 100:+.1f} %; latency p99 first minute "
          f"{summary['latency_p99_first_minute_ms']:.1f} ms, last full minute {summary['latency_p99_last_minute_ms']:.1f} ms;"
          f" node {'still running' if running else 'STOPPED'}  ({args.json})")
    ok = running and summary['frames_dropped'] == 0 and (not np.isfinite(growth) or growth <= 0.05)
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('bag', type=Path)
    parser.add_argument('--minutes', type=float, default=30.0)
    parser.add_argument('--warmup-minutes', type=float, default=2.0, help='memory growth is measured after these')
    parser.add_argument('--json', type=Path, default=Path('out/soak.json'))
    parser.add_argument('--urdf', type=Path, default=None)
    args = parser.parse_args(argv)
    return run_ros_tool(PROG, functools.partial(soak, args))


if __name__ == '__main__':
    sys.exit(main())
