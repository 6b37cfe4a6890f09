"""Accuracy of centerlines against ground truth (numpy only)."""

from __future__ import annotations

import numpy as np

from windrow_centerline.sim.truth import lateral_at


def lateral_errors(line: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per centerline point (K, 3; x lateral, y forward): its lateral minus the truth's at the
    same forward distance; NaN where the truth has no windrow there."""
    line = np.asarray(line, dtype=np.float64).reshape(-1, 3)
    if line.shape[0] == 0:
        return np.empty(0)
    return line[:, 0] - lateral_at(np.asarray(truth, dtype=np.float64).reshape(-1, 3), line[:, 1])


def error_summary(per_frame: list[np.ndarray], frames: int) -> dict[str, float]:
    """RMSE, p95 and max of |error|, bias, over all points; share of frames with a line."""
    values = np.concatenate([e[np.isfinite(e)] for e in per_frame]) if per_frame else np.empty(0)
    with_line = sum(1 for e in per_frame if np.isfinite(e).any())
    if values.size == 0:
        nan = float('nan')
        return {'rmse': nan, 'p95': nan, 'max': nan, 'bias': nan, 'points': 0,
                'frames_with_line': with_line / frames if frames else nan}
    return {
        'rmse': float(np.sqrt(np.mean(values**2))),
        'p95': float(np.percentile(np.abs(values), 95)),
        'max': float(np.max(np.abs(values))),
        'bias': float(np.mean(values)),
        'points': int(values.size),
        'frames_with_line': with_line / frames if frames else float('nan'),
    }
