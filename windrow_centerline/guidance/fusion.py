"""The sensors' lines fused row by row, each row weighed by 1 / sigma^2 (its Centerline.sigma,
from detection/noise.py)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from windrow_centerline.detection.centerline import Centerline


@dataclass(frozen=True, kw_only=True)
class FusedLine:
    """The sensors' centerlines combined per grid row, near to far."""

    rows: np.ndarray
    forward: np.ndarray  # [m], the sensors' forward positions weighed as their laterals
    lateral: np.ndarray  # [m]
    height: np.ndarray  # [m]
    sigma: np.ndarray  # lateral standard deviation [m]
    sensors: np.ndarray  # how many sensors gave the row
    lateral_raw: np.ndarray  # the row centroids fused (before each sensor's fit) [m]
    forward_raw: np.ndarray  # where along the row the centroids' points lie [m]

    def __len__(self) -> int:
        return int(self.rows.size)

    def as_centerline(self, forward_axis: str) -> Centerline:
        return Centerline(rows=self.rows, forward=self.forward, lateral=self.lateral, height=self.height,
                          lateral_raw=self.lateral, forward_axis=forward_axis, sigma=self.sigma)


def fuse(lines: Sequence[tuple[Centerline, np.ndarray]]) -> FusedLine:
    """Inverse-variance mean per row of (centerline, row sigmas) pairs on one grid."""
    present = [(line, sigma) for line, sigma in lines if len(line)]
    if not present:
        nothing = np.empty(0)
        return FusedLine(rows=np.empty(0, dtype=np.int64), forward=nothing, lateral=nothing, height=nothing,
                         sigma=nothing, sensors=np.empty(0, dtype=np.int64),
                         lateral_raw=nothing, forward_raw=nothing)
    rows = np.concatenate([line.rows for line, _ in present])
    weight = np.concatenate([1.0 / sigma**2 for _, sigma in present])
    lateral = np.concatenate([line.lateral for line, _ in present])
    height = np.concatenate([line.height for line, _ in present])
    forward = np.concatenate([line.forward for line, _ in present])
    lateral_raw = np.concatenate([line.lateral_raw for line, _ in present])
    forward_raw = np.concatenate([line.forward if line.forward_raw is None else line.forward_raw
                                  for line, _ in present])
    unique, index = np.unique(rows, return_inverse=True)
    weight_sum = np.bincount(index, weights=weight)

    def weighted_mean(values: np.ndarray) -> np.ndarray:
        return np.bincount(index, weights=weight * values) / weight_sum

    # forward weighed as lateral: the fused point lies on the chord between the sensors' points
    return FusedLine(rows=unique, forward=weighted_mean(forward), lateral=weighted_mean(lateral),
                     height=weighted_mean(height), sigma=1.0 / np.sqrt(weight_sum), sensors=np.bincount(index),
                     lateral_raw=weighted_mean(lateral_raw), forward_raw=weighted_mean(forward_raw))
