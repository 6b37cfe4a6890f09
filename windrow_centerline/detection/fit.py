"""How the row centroids become the line (centerline_fit): the reference's shrinking moving
average, or a robust line or quadratic that keeps what a row says beyond noise."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.params import DetectorSettings


def _weighted_polyfit(x: np.ndarray, y: np.ndarray, degree: int, weights: np.ndarray) -> np.ndarray:
    """Weighted least-squares polynomial (highest power first) by its normal equations: a few
    rows and three unknowns, where np.polyfit's SVD costs ten times as much."""
    vandermonde = np.vander(x, degree + 1)
    weighted = vandermonde * weights[:, None]
    normal, target = weighted.T @ vandermonde, weighted.T @ y
    try:
        return np.linalg.solve(normal, target)
    except np.linalg.LinAlgError:  # rows all at one forward position: the minimum-norm answer
        return np.linalg.lstsq(normal, target, rcond=None)[0]


def robust_polyfit(x: np.ndarray, y: np.ndarray, degree: int, iterations: int = 4) -> np.ndarray:
    """Least-squares polynomial coefficients (highest first) with Huber reweighting, so a row
    pulled off by clutter does not bend the line."""
    weights = np.ones_like(y)
    coefficients = _weighted_polyfit(x, y, degree, weights)
    for _ in range(iterations):
        residual = y - np.polyval(coefficients, x)
        scale = 1.4826 * np.median(np.abs(residual - np.median(residual)))
        limit = 1.345 * max(scale, 0.01)  # 1 cm floor: no reweighting below sensor noise
        weights = np.where(np.abs(residual) <= limit, 1.0, limit / np.maximum(np.abs(residual), 1e-12))
        coefficients = _weighted_polyfit(x, y, degree, weights)
    return coefficients


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average whose window shrinks at the ends (the reference's smoothing).

    Fewer than three values are returned unchanged; an even window is widened by one.
    """
    n = values.size
    if n < 3:
        return values.copy()
    window = max(1, window)
    if window % 2 == 0:
        window += 1
    half = window // 2
    index = np.arange(n)
    start = np.maximum(index - half, 0)
    stop = np.minimum(index + half, n - 1) + 1
    cumulative = np.concatenate(([0.0], np.cumsum(values)))
    return (cumulative[stop] - cumulative[start]) / (stop - start)


def fit_line(centerline: Centerline, settings: DetectorSettings) -> Centerline:
    """The row centroids made into the line, as ``centerline_fit`` says.

    moving_average: the reference's shrinking moving average over the rows found. line /
    quadratic: a robust fit of the centroids against where their points lie along the row,
    read off at the row centres (a quadratic needs four rows, a line two; fewer: as found);
    of each row's residual r the part r^2 / (r^2 + fit_residual_sigma^2) is kept, none of a
    shadowed row's (its centroid is what shows past a nearer part, not the windrow's centre).
    """
    raw = centerline.lateral_raw
    if settings.centerline_fit == 'moving_average':
        lateral = moving_average(raw, settings.smoothing_window)
    else:
        degree = 2 if settings.centerline_fit == 'quadratic' and raw.size >= 4 else 1
        if raw.size >= degree + 1:
            along = centerline.forward_raw if centerline.forward_raw is not None else centerline.forward
            coefficients = robust_polyfit(along, raw, degree)
            lateral = np.polyval(coefficients, centerline.forward)
            sigma = settings.fit_residual_sigma
            if sigma > 0:
                # keep what a row says beyond noise: a real bend of the windrow is not smoothed away
                residual = raw - np.polyval(coefficients, along)
                kept = residual**2 / (residual**2 + sigma**2)
                if centerline.shadowed is not None:
                    kept = np.where(centerline.shadowed, 0.0, kept)
                lateral = lateral + kept * residual
        else:
            lateral = raw.copy()
    return replace(centerline, lateral=lateral)
