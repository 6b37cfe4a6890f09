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

    def latencies_ms(self) -> np.ndarray:
        return np.array([(self.answered[s] - self.sent[s]) * 1e3 for s in self.sent if s in self.answered])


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
            'transport_ms_mean': times.transport_ms_mean,
            'wait_ms_mean': times.wait_ms_mean,
            'answer_ms_mean': stats['mean'] - times.transport_ms_mean,
            'counted_lost_by_node': times.node_lost,
        }
    return report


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
    shares = [row['node_cpu_percent'] for row in report.values() if 'node_cpu_percent' in row]
    if shares:
        lines.append(f'node process: {shares[0]:.1f} % of one core (its own CPU time while the bag played)')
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
