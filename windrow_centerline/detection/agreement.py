"""Inter-sensor agreement of two centerlines, as the windrow paper scores it."""

from __future__ import annotations

import numpy as np

from windrow_centerline.detection.centerline import Centerline

PAIR_MAX_DIFF = 0.05  # [s]: two sensors' clouds this near in time are a frame pair, as the paper pairs them


def common_rows(a: Centerline, b: Centerline) -> tuple[np.ndarray, np.ndarray]:
    """Indices into ``a`` and ``b`` of the grid rows both centerlines have (by row index: each
    sensor reads its row where its points lie, not at one shared forward position)."""
    _, in_a, in_b = np.intersect1d(a.rows, b.rows, assume_unique=True, return_indices=True)
    return in_a, in_b


def _slope(forward_a: float, forward_b: float, lateral_a: float, lateral_b: float) -> float:
    span = forward_b - forward_a
    return float((lateral_b - lateral_a) / span) if span > 1e-9 else 0.0


def lateral_on_line(line: Centerline, forward: np.ndarray) -> np.ndarray:
    """The line's lateral position at ``forward``: straight between its points, and beyond its
    ends along the end segment (one point: its lateral)."""
    if len(line) == 1:
        return np.full(np.shape(forward), float(line.lateral[0]))
    order = np.argsort(line.forward)
    along, lateral = line.forward[order], line.lateral[order]
    out = np.interp(forward, along, lateral)
    before, after = forward < along[0], forward > along[-1]
    # end segments as slopes; two points at one forward position (degenerate) extend flat
    first = _slope(along[0], along[1], lateral[0], lateral[1])
    last = _slope(along[-2], along[-1], lateral[-2], lateral[-1])
    out[before] = lateral[0] + (forward[before] - along[0]) * first
    out[after] = lateral[-1] + (forward[after] - along[-1]) * last
    return out


def mean_lateral_offset(a: Centerline, b: Centerline) -> float | None:
    """Mean of (a - b) lateral positions over the common rows [m]; None without common rows.

    Each row's offset is taken at one forward distance, midway between where the two lines
    put that row's point (with row_centroid points each sensor reads a row where its points
    lie; on a line at a heading, points a few cm apart along it differ laterally without any
    disagreement). With the paper's row-centre points this is its per-row difference exactly.
    """
    in_a, in_b = common_rows(a, b)
    if in_a.size == 0:
        return None
    forward = (a.forward[in_a] + b.forward[in_b]) / 2
    return float(np.mean(lateral_on_line(a, forward) - lateral_on_line(b, forward)))


def paper_score(a: Centerline, b: Centerline) -> float | None:
    """The paper's agreement score: 1 - |mean lateral offset| in metres (1 is perfect)."""
    offset = mean_lateral_offset(a, b)
    return None if offset is None else 1.0 - abs(offset)
