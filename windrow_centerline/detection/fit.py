"""How the row centroids become the line (centerline_fit): the reference's shrinking moving
average, or a robust line or quadratic that keeps what a row says beyond noise."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from windrow_centerline.choices import CenterlineFit
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.noise import row_sigmas
from windrow_centerline.settings import DetectorSettings


def _weighted_polyfit(x: np.ndarray, y: np.ndarray, degree: int, weights: np.ndarray) -> np.ndarray:
    """Weighted least-squares polynomial (highest power first) by its normal equations: a few
    rows and two or three unknowns, where np.polyfit's SVD costs ten times as much."""
    powers = x[:, None] ** _POWERS[degree]  # the Vandermonde matrix
    weighted = powers * weights[:, None]
    normal, target = weighted.T @ powers, weighted.T @ y
    solved = _solve_small(normal.tolist(), target.tolist())
    if solved is None:  # rows all at one forward position: the minimum-norm answer
        return np.linalg.lstsq(normal, target, rcond=None)[0]
    return np.array(solved)


_POWERS = {1: np.array([1.0, 0.0]), 2: np.array([2.0, 1.0, 0.0])}


def _solve_small(a: list[list[float]], b: list[float]) -> list[float] | None:
    """A 2 x 2 or 3 x 3 system by Cramer's rule in Python floats (np.linalg.solve's checks
    cost more than the arithmetic here); None if it is singular."""
    if len(b) == 2:
        det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
        if det == 0.0:
            return None
        return [(b[0] * a[1][1] - a[0][1] * b[1]) / det, (a[0][0] * b[1] - b[0] * a[1][0]) / det]
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    minor0, minor1, minor2 = a11 * a22 - a12 * a21, a10 * a22 - a12 * a20, a10 * a21 - a11 * a20
    det = a00 * minor0 - a01 * minor1 + a02 * minor2
    if det == 0.0:
        return None
    b0, b1, b2 = b
    return [(b0 * minor0 - a01 * (b1 * a22 - a12 * b2) + a02 * (b1 * a21 - a11 * b2)) / det,
            (a00 * (b1 * a22 - a12 * b2) - b0 * minor1 + a02 * (a10 * b2 - b1 * a20)) / det,
            (a00 * (a11 * b2 - b1 * a21) - a01 * (a10 * b2 - b1 * a20) + b0 * minor2) / det]


def _polyval(coefficients: np.ndarray, x: np.ndarray) -> np.ndarray:
    """np.polyval's Horner scheme, the same numbers without its wrapper (a fit evaluates five times)."""
    y = coefficients[0] * x + coefficients[1]
    for c in coefficients[2:]:
        y = y * x + c
    return y


def _median(values: np.ndarray) -> float:
    """np.median of a few values, by a sort (np.median's wrapper costs ten times the sort)."""
    ordered = np.sort(values)
    n = ordered.size
    return 0.5 * (ordered[(n - 1) // 2] + ordered[n // 2])


def robust_polyfit(x: np.ndarray, y: np.ndarray, degree: int, iterations: int = 4,
                   noise: np.ndarray | None = None) -> np.ndarray:
    """Least-squares polynomial coefficients (highest first) with Huber reweighting, so a row
    pulled off by clutter does not bend the line. ``noise``: each value's standard deviation
    relative to the others' (None: all alike); values weigh 1 / noise^2, and a residual counts
    as an outlier by how far it lies outside its own noise."""
    relative = np.ones_like(y) if noise is None else noise
    prior = 1.0 / relative**2
    coefficients = _weighted_polyfit(x, y, degree, prior)
    weights = np.ones_like(y)  # the first fit's
    for _ in range(iterations):
        residual = (y - _polyval(coefficients, x)) / relative
        scale = 1.4826 * _median(np.abs(residual - _median(residual)))
        limit = 1.345 * max(scale, 0.01)  # 1 cm floor: no reweighting below sensor noise
        reweighted = np.where(np.abs(residual) <= limit, 1.0, limit / np.maximum(np.abs(residual), 1e-12))
        # the same weights give the same coefficients again: so would every iteration after
        if np.array_equal(reweighted, weights):
            break
        weights = reweighted
        coefficients = _weighted_polyfit(x, y, degree, prior * weights)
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


# A row's noise counts in the fit up to this many times a full row's (its weight down to 1 / 4):
# weighed by its full noise, a far stereo row barely holds the quadratic's far end, and a row
# given by the fit there (shadowed) is extrapolated from the near rows (22 cm off on
# irregular_stress, tuning seeds 10-19, against 15 cm unweighted).
MAX_RELATIVE_NOISE = 2.0


def fit_line(centerline: Centerline, settings: DetectorSettings) -> Centerline:
    """The row centroids made into the line, as ``centerline_fit`` says, with each row's sigma
    (noise.row_sigmas: the settings' row_sigma, and range for a stereo sensor's).

    moving_average: the reference's shrinking moving average over the rows found. line /
    quadratic: a robust fit of the centroids against where their points lie along the row,
    each weighed by its noise (up to MAX_RELATIVE_NOISE), read off at the row centres (a
    quadratic needs four rows, a line two; fewer: as found); of each row's residual r the part
    r^2 / (r^2 + s^2) is kept, s = fit_residual_sigma scaled by the row's sigma / row_sigma (what
    the windrow does beyond a quadratic is kept where it stands out of the row's noise), none of a
    shadowed row's (its centroid is what shows past a nearer part, not the windrow's centre).
    """
    raw = centerline.lateral_raw
    sigma_rows = row_sigmas(centerline, settings.row_sigma, settings.stereo)
    if settings.centerline_fit == CenterlineFit.MOVING_AVERAGE:
        lateral = moving_average(raw, settings.smoothing_window)
    else:
        degree = 2 if settings.centerline_fit == CenterlineFit.QUADRATIC and raw.size >= 4 else 1
        if raw.size >= degree + 1:
            along = centerline.forward_raw if centerline.forward_raw is not None else centerline.forward
            relative = sigma_rows / settings.row_sigma
            coefficients = robust_polyfit(along, raw, degree, noise=np.minimum(relative, MAX_RELATIVE_NOISE))
            lateral = _polyval(coefficients, centerline.forward)
            keep_sigma = settings.fit_residual_sigma
            if keep_sigma > 0:
                # keep what a row says beyond its noise: a real bend of the windrow is not smoothed away
                residual = raw - _polyval(coefficients, along)
                scale = keep_sigma * relative
                kept = residual**2 / (residual**2 + scale**2)
                if centerline.shadowed is not None:
                    kept = np.where(centerline.shadowed, 0.0, kept)
                lateral = lateral + kept * residual
        else:
            lateral = raw.copy()
    return replace(centerline, lateral=lateral, sigma=sigma_rows)
