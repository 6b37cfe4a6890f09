"""Whether the truth-free figure tells what the truth tells: on simulated drives (their GNSS/INS and
their truth both in the bag), each setting's consistency to the map beside its RMSE against the
truth, and the two rankings of a sweep side by side.

The relation: a row's distance to the map is its own error less the map's error there. The map is
the median of the 40-odd rows seen at each place, so it takes in what all frames share there (a
bias of the method, the GNSS position error, which wanders over seconds) and leaves each frame's
own: the consistency is the truth RMSE less the shared part, plus the pose's share that differs
between frames (a heading error times the range: 0.1 deg is 1.4 cm at 8 m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from windrow_centerline.evaluation.bags import FrameLine
from windrow_centerline.evaluation.mapping import StampedLine, map_drive
from windrow_centerline.evaluation.metrics import lateral_errors
from windrow_centerline.poses import PoseTrack

WITHIN = 0.001  # [m]: a truth-free pick this close to the truth's best RMSE counts as the same


@dataclass(frozen=True)
class SettingFigures:
    """One setting over the drives: per sensor the pooled consistency RMSE and truth RMSE [m]."""

    values: dict[str, Any]
    consistency: dict[str, float]
    truth: dict[str, float]

    @property
    def consistency_all(self) -> float:
        return _pooled(self.consistency)

    @property
    def truth_all(self) -> float:
        return _pooled(self.truth)


def _pooled(per_sensor: dict[str, float]) -> float:
    values = [v for v in per_sensor.values() if np.isfinite(v)]
    return float(np.sqrt(np.mean(np.square(values)))) if values else float('nan')


def drive_figures(track: PoseTrack, lines: Sequence[FrameLine]) -> tuple[dict[str, tuple[float, int]],
                                                                             dict[str, tuple[float, int]]]:
    """Per sensor (sum of squares, rows) of the consistency to the map and of the error against the
    truth, rows 4-10 m ahead, for one drive's lines under one setting."""
    mapped = map_drive(track, [StampedLine(f.sensor, f.stamp, f.line) for f in lines])
    consistency = {sensor: (bands['all']['rmse_m'] ** 2 * bands['all']['rows'], bands['all']['rows'])
                   for sensor, bands in mapped.consistency.items()}
    truth: dict[str, tuple[float, int]] = {}
    for frame in lines:
        if frame.truth is None:
            continue
        errors = lateral_errors(frame.line, frame.truth)
        errors = errors[np.isfinite(errors)]
        squares, rows = truth.get(frame.sensor, (0.0, 0))
        truth[frame.sensor] = (squares + float(np.sum(errors ** 2)), rows + int(errors.size))
    return consistency, truth


def combine(values: dict[str, Any], drives: Sequence[tuple[dict, dict]]) -> SettingFigures:
    """One setting's figures pooled over its drives."""
    def pooled(index: int) -> dict[str, float]:
        out = {}
        for sensor in sorted({s for drive in drives for s in drive[index]}):
            squares = sum(drive[index].get(sensor, (0.0, 0))[0] for drive in drives)
            rows = sum(drive[index].get(sensor, (0.0, 0))[1] for drive in drives)
            out[sensor] = float(np.sqrt(squares / rows)) if rows else float('nan')
        return out

    return SettingFigures(values, pooled(0), pooled(1))


def picks(figures: Sequence[SettingFigures]) -> dict[str, Any]:
    """The best setting by the truth-free figure and by the truth, and whether they agree: the same,
    or the truth-free pick's truth RMSE within WITHIN of the truth's best."""
    by_consistency = min(range(len(figures)), key=lambda i: figures[i].consistency_all)
    by_truth = min(range(len(figures)), key=lambda i: figures[i].truth_all)
    gap = figures[by_consistency].truth_all - figures[by_truth].truth_all
    return {'by_consistency': by_consistency, 'by_truth': by_truth, 'truth_rmse_gap_m': float(gap),
            'agree': by_consistency == by_truth or gap <= WITHIN}
