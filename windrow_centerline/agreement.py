"""Inter-sensor agreement of two centerlines, as the windrow paper scores it."""

from __future__ import annotations

import numpy as np

from windrow_centerline.detector import Centerline

# Row centres of two centerlines from the same grid are equal; this only absorbs rounding.
_ROW_MATCH_TOLERANCE = 1e-6


def common_rows(a: Centerline, b: Centerline) -> tuple[np.ndarray, np.ndarray]:
    """Indices into ``a`` and ``b`` of the forward rows both centerlines have."""
    if len(a) == 0 or len(b) == 0:
        return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64)
    nearest = np.abs(a.forward[:, None] - b.forward[None, :])
    in_a, in_b = np.nonzero(nearest <= _ROW_MATCH_TOLERANCE)
    return in_a, in_b


def mean_lateral_offset(a: Centerline, b: Centerline) -> float | None:
    """Mean of (a - b) lateral positions over the common rows [m]; None without common rows."""
    in_a, in_b = common_rows(a, b)
    if in_a.size == 0:
        return None
    return float(np.mean(a.lateral[in_a] - b.lateral[in_b]))


def paper_score(a: Centerline, b: Centerline) -> float | None:
    """The paper's agreement score: 1 - |mean lateral offset| in metres (1 is perfect)."""
    offset = mean_lateral_offset(a, b)
    return None if offset is None else 1.0 - abs(offset)
