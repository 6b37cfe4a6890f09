"""PNG figures (matplotlib, Agg: no display needed)."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Mapping

import numpy as np

if TYPE_CHECKING:  # matplotlib is imported only when a figure is drawn
    from matplotlib.figure import Figure

SENSOR_COLOURS = {'ouster': '#00b7c7', 'zed': '#ff8c00'}


def pyplot() -> ModuleType:
    """matplotlib's pyplot on the Agg backend (no display), imported here: matplotlib is optional
    (the package's ``plots`` extra), and only a tool that draws needs it."""
    import matplotlib  # noqa: PLC0415 - the optional dependency, where a figure is drawn

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # noqa: PLC0415 - after the backend is chosen

    return plt


def demo_figure(path: Path, cloud: np.ndarray, lines: Mapping[str, np.ndarray], truth: np.ndarray | None,
                errors: Mapping[str, tuple[np.ndarray, np.ndarray]],
                latencies: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str) -> None:
    """Left: top-down height map of one frame (vehicle frame), both sensors' centerlines and the
    truth. Right: lateral error and end-to-end latency over time."""
    plt = pyplot()
    figure, (top, series) = plt.subplots(1, 2, figsize=(13, 6.5), gridspec_kw={'width_ratios': [1, 1.5]})
    near = (np.abs(cloud[:, 0]) < 4) & (cloud[:, 1] > 0) & (cloud[:, 1] < 14)
    shown = cloud[near]
    low, high = np.percentile(shown[:, 2], [2, 99.5]) if shown.size else (0, 1)
    image = top.scatter(shown[:, 0], shown[:, 1], c=shown[:, 2], s=1.5, cmap='viridis', vmin=low, vmax=high)
    figure.colorbar(image, ax=top, label='height in base_link [m]', fraction=0.05)
    if truth is not None and len(truth):
        top.plot(truth[:, 0], truth[:, 1], '--', color='#e0218a', lw=1.8, label='ground truth')
    for (sensor, line), marker in zip(lines.items(), 'os^v'):
        if len(line):
            top.plot(line[:, 0], line[:, 1], marker + '-', color=SENSOR_COLOURS.get(sensor), lw=1.5, ms=6,
                     mfc='none', mew=1.5, label=f'{sensor} centerline')
    top.axhspan(4, 10, color='white', alpha=0.06)
    top.set(xlim=(-4, 4), ylim=(0, 14), xlabel='lateral x [m]', ylabel='forward y [m]', aspect='equal',
            title='one frame, top-down')
    top.legend(loc='upper left', fontsize=8)
    for sensor, (times, values) in errors.items():
        series.plot(times, values * 100, '.-', color=SENSOR_COLOURS.get(sensor), label=f'{sensor} lateral error')
    series.axhline(0, color='grey', lw=0.5)
    series.set(xlabel='time [s]', ylabel='mean lateral error over the rows [cm]', title=title)
    latency_axis = series.twinx()
    for sensor, (times, values) in latencies.items():
        latency_axis.plot(times, values, ':', color=SENSOR_COLOURS.get(sensor), alpha=0.8, label=f'{sensor} latency')
    latency_axis.set_ylabel('end-to-end latency [ms]')
    handles = series.get_legend_handles_labels()
    more = latency_axis.get_legend_handles_labels()
    series.legend(handles[0] + more[0], handles[1] + more[1], loc='upper right', fontsize=8)
    figure.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f'.{path.name}.partial.png')
    figure.savefig(partial, dpi=110)
    plt.close(figure)
    partial.replace(path)


def evaluation_figures(folder: Path, result: dict) -> None:
    """Score over time, the best and worst frame overlays, and the lateral position histogram."""
    plt = pyplot()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    agreement, lines = result['agreement'], result['lines']
    series = np.array(agreement['series']).reshape(-1, 2)
    figure, axis = plt.subplots(figsize=(10, 4))
    if len(series):
        axis.plot(series[:, 0] - series[0, 0], series[:, 1], '.-')
    axis.set(xlabel='recording time [s]', ylabel=f"{agreement['score']} score", title='agreement over time')
    _save(figure, folder / 'score_over_time.png', plt)
    by_stamp = {(f.sensor, round(f.stamp, 6)): f for f in lines}
    for label in ('best', 'worst'):
        for rank, frame in enumerate(agreement[label], 1):
            figure, axis = plt.subplots(figsize=(5, 7))
            for sensor, stamp in (('ouster', frame['ouster_stamp']), ('zed', frame['zed_stamp'])):
                line = by_stamp[(sensor, round(stamp, 6))].line
                axis.plot(line[:, 0], line[:, 1], 'o-', color=SENSOR_COLOURS[sensor], label=sensor)
                truth = by_stamp[(sensor, round(stamp, 6))].truth
                if truth is not None and sensor == 'ouster':
                    axis.plot(truth[:, 0], truth[:, 1], '--', color='#e0218a', label='ground truth')
            axis.set(xlim=(-2, 2), ylim=(3, 11), xlabel='lateral x [m]', ylabel='forward y [m]', aspect='equal',
                     title=f"{label} {rank}: score {frame['score']:.3f}")
            axis.legend(fontsize=8)
            _save(figure, folder / f'{label}_{rank}.png', plt)
    figure, axis = plt.subplots(figsize=(7, 4))
    for sensor in ('ouster', 'zed'):
        values = [f.line[:, 0] for f in lines if f.sensor == sensor and len(f.line)]
        if values:
            axis.hist(np.concatenate(values), bins=40, alpha=0.6, color=SENSOR_COLOURS[sensor], label=sensor)
    axis.set(xlabel='centerline lateral position [m]', ylabel='points', title='lateral position')
    axis.legend()
    _save(figure, folder / 'lateral_histogram.png', plt)


def _save(figure: Figure, path: Path, plt: ModuleType) -> None:
    partial = path.with_name(f'.{path.name}.partial.png')
    figure.tight_layout()
    figure.savefig(partial, dpi=100)
    plt.close(figure)
    partial.replace(path)


def map_figure(path: Path, windrow: np.ndarray, vehicle: np.ndarray, along: Mapping[str, tuple[np.ndarray, np.ndarray]],
               consistency: Mapping[str, Mapping[str, Mapping]], frame: str) -> None:
    """Left: the windrow map over the vehicle's path from above (``windrow``, ``vehicle``: (N, 2+) in
    the pose's local frame). Middle: both along the drive, as offsets from the path's smoothed
    curve (``along``: name -> (stations, offsets) [m]). Right: each sensor's consistency (RMSE and
    p95 to the map) by range band."""
    plt = pyplot()
    figure, (top, side, bars) = plt.subplots(1, 3, figsize=(16, 6.5), gridspec_kw={'width_ratios': [0.7, 1.4, 1]})
    top.plot(vehicle[:, 0], vehicle[:, 1], '-', color='#888888', lw=1.2, label='vehicle path (base_link)')
    if len(windrow):
        top.plot(windrow[:, 0], windrow[:, 1], '-', color='#2a9d3a', lw=2.0, label='windrow map')
    top.set(xlabel=f'{frame} x (east) [m]', ylabel=f'{frame} y (north) [m]', aspect='equal', title='from above')
    top.legend(loc='best', fontsize='small')
    for (name, (stations, offsets)), colour in zip(along.items(), ('#2a9d3a', '#888888')):
        side.plot(stations, offsets * 100, '-', color=colour, lw=1.5, label=name)
    side.set(xlabel='along the drive [m]', ylabel='left of the smoothed path [cm]', title='the map and the path along the drive')
    side.legend(loc='best')
    sensors = list(consistency)
    bands = [band for band in next(iter(consistency.values()), {}) if band != 'all']
    width = 0.8 / max(1, len(sensors))
    for index, sensor in enumerate(sensors):
        rmse = [consistency[sensor][band]['rmse_m'] * 100 for band in bands]
        p95 = [consistency[sensor][band]['p95_m'] * 100 for band in bands]
        at = np.arange(len(bands)) + (index - (len(sensors) - 1) / 2) * width
        bars.bar(at, rmse, width, color=SENSOR_COLOURS.get(sensor), label=f'{sensor} RMSE')
        bars.plot(at, p95, 'v', color='black', ms=6, label='p95' if index == 0 else None)
    bars.set(xticks=np.arange(len(bands)), xticklabels=bands, xlabel='range ahead', ylabel='lateral distance to the map [cm]',
             title='consistency by range')
    bars.legend(loc='upper left')
    _save(figure, path, plt)
