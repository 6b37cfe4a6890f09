"""Row noise of a sensor's centerline, and the sensors' lines fused row by row.

Each row's lateral centroid gets a standard deviation from what makes it trustworthy:
the points in its ridge cells, how high the ridge stands above the ground, and for
stereo the range (depth noise grows with its square). Fusion weighs rows by 1 / sigma^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from windrow_centerline.detection.centerline import Centerline

# A row of this many ridge points and a crest this high has row_sigma; fewer or lower, more.
_FULL_ROW_POINTS = 30.0
_FULL_CREST = 0.2  # [m]
_STEREO_REFERENCE_RANGE = 5.0  # [m] where a stereo row has row_sigma


def row_sigmas(line: Centerline, row_sigma: float, stereo: bool) -> np.ndarray:
    """Lateral standard deviation [m] of each row centroid of ``line``."""
    sigma = np.full(len(line), row_sigma)
    if line.point_count is not None:
        sigma *= np.sqrt(np.maximum(1.0, _FULL_ROW_POINTS / np.maximum(line.point_count, 1.0)))
    if line.crest is not None:
        sigma *= np.maximum(1.0, _FULL_CREST / np.maximum(line.crest, 1e-3))
    if stereo:
        sigma *= np.maximum(1.0, (line.forward / _STEREO_REFERENCE_RANGE) ** 2)
    return sigma


@dataclass(frozen=True)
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
        return Centerline(self.rows, self.forward, self.lateral, self.height, self.lateral, forward_axis)


def fuse(lines: Sequence[tuple[Centerline, np.ndarray]]) -> FusedLine:
    """Inverse-variance mean per row of (centerline, row sigmas) pairs on one grid."""
    present = [(line, sigma) for line, sigma in lines if len(line)]
    if not present:
        nothing = np.empty(0)
        return FusedLine(np.empty(0, dtype=np.int64), nothing, nothing, nothing, nothing, np.empty(0, dtype=np.int64),
                         nothing, nothing)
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
    return FusedLine(unique, weighted_mean(forward), weighted_mean(lateral),
                     weighted_mean(height), 1.0 / np.sqrt(weight_sum), np.bincount(index),
                     weighted_mean(lateral_raw), weighted_mean(forward_raw))
