"""Hardware-in-the-loop figures from publish and answer times (pure Python, no rclpy)."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
import io
import json
from pathlib import Path

import numpy as np

from windrow_centerline.io.files import write_atomically


@dataclass
class SensorTimes:
    """Publish time per cloud stamp, and answer time and line per stamp."""

    sent: dict[float, float] = field(default_factory=dict)
    answered: dict[float, float] = field(default_factory=dict)
    lines: dict[float, np.ndarray] = field(default_factory=dict)
    node_ms_mean: float = float('nan')
    node_ms_max: float = float('nan')
    transport_ms_mean: float = float('nan')  # the cloud's DDS transport to the node (NaN: not known, Humble)
    wait_ms_mean: float = float('nan')  # from its arrival at the node to its callback (NaN: not known, Humble)
    node_lost: int | None = None  # clouds the node counted lost on the way (its diagnostics), if it says
    stage_ms: dict[str, float] = field(default_factory=dict)  # the node's mean milliseconds per stage of its callback

    def latencies_ms(self) -> np.ndarray:
        return np.array([(self.answered[s] - self.sent[s]) * 1e3 for s in self.sent if s in self.answered])


@dataclass(frozen=True)
class ProcessSample:
    """The node's process figures of one diagnostics message (its 'process' status and the
    sensors' processed counts), with when the replay received it."""

    received: float  # [s] the replay's monotonic clock
    cpu_s: float  # the node process's CPU time, all threads
    clock_s: float  # the node's monotonic clock
    executor_s: float = float('nan')  # the CPU time of its executor's thread (every callback runs there)
    callbacks_s: float = float('nan')  # the cloud callbacks' time, summed
    clouds: int = 0  # clouds processed


def cpu_split(samples: list[ProcessSample], started: float, ended: float) -> dict[str, float]:
    """The node's CPU between its first and last diagnostics received from ``started`` to
    ``ended``, over its own clock: in percent of one core ('node_cpu_percent', and split into
    'callbacks', 'executor_rest' (taking messages, the executor, timers) and 'other_threads' (the
    DDS ones)), and in milliseconds per cloud processed; NaN where not known."""
    during = [s for s in samples if started <= s.received <= ended]
    keys = ('node_cpu_percent', 'callbacks_percent', 'executor_rest_percent', 'other_threads_percent',
            'callback_ms_per_cloud', 'executor_rest_ms_per_cloud', 'other_threads_ms_per_cloud')
    split = dict.fromkeys(keys, float('nan'))
    if len(during) < 2 or during[-1].clock_s <= during[0].clock_s:
        return split
    first, last = during[0], during[-1]
    span, clouds = last.clock_s - first.clock_s, last.clouds - first.clouds
    parts = {'callbacks': last.callbacks_s - first.callbacks_s,
             'executor_rest': (last.executor_s - first.executor_s) - (last.callbacks_s - first.callbacks_s),
             'other_threads': (last.cpu_s - first.cpu_s) - (last.executor_s - first.executor_s)}
    split['node_cpu_percent'] = 100.0 * (last.cpu_s - first.cpu_s) / span
    for name, seconds in parts.items():
        split[f'{name}_percent'] = 100.0 * seconds / span
        split[f"{name.removesuffix('s')}_ms_per_cloud"] = 1e3 * seconds / clouds if clouds > 0 else float('nan')
    return split


def summarize(sensors: dict[str, SensorTimes], duration: float) -> dict[str, dict]:
    """Per sensor: frames in/out/dropped, output rate, latency statistics, node processing, the
    clouds' transport to the node, their wait there before the callback, and the answer time (the
    mean latency less that transport)."""
    report = {}
    for name, times in sensors.items():
        latency = times.latencies_ms()
        frames_out = int(latency.size)
        stats = ({'mean': float(latency.mean()), 'p50': float(np.percentile(latency, 50)),
                  'p99': float(np.percentile(latency, 99)), 'max': float(latency.max())}
                 if frames_out else {k: float('nan') for k in ('mean', 'p50', 'p99', 'max')})
        report[name] = {
            'frames_in': len(times.sent),
            'frames_out': frames_out,
            'dropped': len(times.sent) - frames_out,
            'output_rate_hz': frames_out / duration if duration > 0 else float('nan'),
            'latency_ms': stats,
            'node_processing_ms': {'mean': times.node_ms_mean, 'max': times.node_ms_max},
            'node_stage_ms': times.stage_ms,
            'transport_ms_mean': times.transport_ms_mean,
            'wait_ms_mean': times.wait_ms_mean,
            'answer_ms_mean': stats['mean'] - times.transport_ms_mean,
            'counted_lost_by_node': times.node_lost,
        }
    return report


# The node's callback stages outside the core (decode to ridge points, as make benchmark times it).
NOT_CORE_STAGES = ('guidance', 'publish', 'publish_line', 'publish_guidance')


def add_core_ratios(report: dict[str, dict], back_to_back_ms: dict[str, float], paced_ms: dict[str, float]) -> None:
    """Per sensor: the core's mean ms on the same clouds outside the node (back to back, and paced
    at 1x), the core as the node's own stages timed it, and the callback over each."""
    for name, row in report.items():
        callback = row['node_processing_ms']['mean']
        in_node = sum(ms for stage, ms in row['node_stage_ms'].items() if stage not in NOT_CORE_STAGES)
        core = back_to_back_ms.get(name, float('nan'))
        row.update(core_ms_back_to_back=core, core_ms_paced=paced_ms.get(name, float('nan')),
                   core_ms_in_node=in_node if row['node_stage_ms'] else float('nan'),
                   callback_over_core=callback / core if core > 0 else float('nan'),
                   callback_over_core_in_node=callback / in_node if in_node > 0 else float('nan'))


def unaccounted_drops(report: dict[str, dict]) -> dict[str, int]:
    """Per sensor, the clouds neither answered nor counted lost by the node (a busy machine drops
    clouds at 1x and the node says so; a drop it does not count is a fault)."""
    unaccounted = {name: row['dropped'] - (row['counted_lost_by_node'] or 0) for name, row in report.items()}
    return {name: count for name, count in unaccounted.items() if count > 0}


def table(report: dict[str, dict]) -> str:
    lines = [f"{'sensor':10s} {'in':>6s} {'out':>6s} {'dropped':>8s} {'rate Hz':>8s}   "
             f"{'latency ms: mean':>16s} {'p50':>7s} {'p99':>7s} {'max':>7s}   {'node ms: mean':>13s} {'max':>7s}   "
             f"{'transport':>9s} {'wait':>6s} {'answer':>7s}"]
    for name, row in report.items():
        lat, node = row['latency_ms'], row['node_processing_ms']
        lines.append(f"{name:10s} {row['frames_in']:6d} {row['frames_out']:6d} {row['dropped']:8d} "
                     f"{row['output_rate_hz']:8.2f}   {lat['mean']:16.2f} {lat['p50']:7.2f} {lat['p99']:7.2f} "
                     f"{lat['max']:7.2f}   {node['mean']:13.2f} {node['max']:7.2f}   "
                     f"{row['transport_ms_mean']:9.2f} {row['wait_ms_mean']:6.2f} {row['answer_ms_mean']:7.2f}")
    first = next(iter(report.values()), {})
    if 'node_cpu_percent' in first:
        lines.append(f"node process: {first['node_cpu_percent']:.1f} % of one core (its own CPU time while the bag "
                     f"played): callbacks {first['callbacks_percent']:.1f} %, taking messages and the executor "
                     f"{first['executor_rest_percent']:.1f} %, DDS threads {first['other_threads_percent']:.1f} %")
    for name, row in report.items():
        if 'callback_over_core' in row:
            lines.append(f"{name}: callback {row['node_processing_ms']['mean']:.2f} ms = "
                         f"{row['callback_over_core']:.2f}x the core on the same clouds back to back "
                         f"({row['core_ms_back_to_back']:.2f} ms; {row['core_ms_paced']:.2f} ms paced at 1x), "
                         f"{row['callback_over_core_in_node']:.2f}x the core's stages in the node "
                         f"({row['core_ms_in_node']:.2f} ms)")
    return '\n'.join(lines)


def csv_text(report: dict[str, dict]) -> str:
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(['sensor', 'frames_in', 'frames_out', 'dropped', 'output_rate_hz', 'latency_mean_ms',
                     'latency_p50_ms', 'latency_p99_ms', 'latency_max_ms', 'node_ms_mean', 'node_ms_max',
                     'transport_ms_mean', 'wait_ms_mean', 'answer_ms_mean'])
    for name, row in report.items():
        lat, node = row['latency_ms'], row['node_processing_ms']
        writer.writerow([name, row['frames_in'], row['frames_out'], row['dropped'], f"{row['output_rate_hz']:.3f}",
                         *(f'{lat[k]:.3f}' for k in ('mean', 'p50', 'p99', 'max')),
                         f"{node['mean']:.3f}", f"{node['max']:.3f}", f"{row['transport_ms_mean']:.3f}",
                         f"{row['wait_ms_mean']:.3f}", f"{row['answer_ms_mean']:.3f}"])
    return out.getvalue()


def write_report(report: dict[str, dict], json_path: Path | None, csv_path: Path | None, extra: dict | None = None) -> None:
    if json_path is not None:
        write_atomically(json_path, json.dumps({'sensors': report, **(extra or {})}, indent=2) + '\n')
    if csv_path is not None:
        write_atomically(csv_path, csv_text(report))
