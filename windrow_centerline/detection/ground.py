"""The ground under the grid: a straight line across each row through its lowest cells, or one
cross slope shared by the rows; each row's tilt against the mean (what a LiDAR lends a stereo
cloud)."""

from __future__ import annotations

import numpy as np

from windrow_centerline.choices import GroundModel
from windrow_centerline.detection.grid import HeightGrid, cell_centres
from windrow_centerline.settings import DetectorSettings

# A row's ground line needs ground cells this far apart [m] for a slope of its own (see _row_lines).
_MIN_GROUND_SPAN = 1.5


def _row_lines(heights: np.ndarray, chosen: np.ndarray, cell_lateral: np.ndarray) -> np.ndarray:
    """Least-squares line across each row through its ``chosen`` cells.

    A row whose chosen cells span less than _MIN_GROUND_SPAN (the ground seen on one side of
    the windrow only, or one cell) takes the slope of the rows that span it, pooled: a slope from
    a metre of ground is mostly noise, and extrapolated across the row it lifts the far side into
    a ridge. With no row that wide, such a row keeps its own slope (a single cell: a constant)."""
    weight = chosen.astype(np.float64)
    x = cell_lateral  # broadcast against the rows
    y = np.where(chosen, heights, 0.0)
    s0 = weight.sum(axis=1)
    s1 = (weight * x).sum(axis=1)
    s2 = (weight * x * x).sum(axis=1)
    sy = y.sum(axis=1)
    sxy = (y * x).sum(axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):
        sxx_centred = s2 - s1 * s1 / s0
        sxy_centred = sxy - s1 * sy / s0
        slope = np.where(sxx_centred > 1e-12, sxy_centred / sxx_centred, 0.0)
        span = np.where(chosen, x, -np.inf).max(axis=1) - np.where(chosen, x, np.inf).min(axis=1)
        wide = (s0 > 0) & (span >= _MIN_GROUND_SPAN)
        if wide.any():
            pooled = float(sxy_centred[wide].sum() / max(float(sxx_centred[wide].sum()), 1e-12))
            slope = np.where(wide, slope, pooled)
        offset = np.where(s0 > 0, (sy - slope * s1) / s0, 0.0)
    return offset[:, None] + slope[:, None] * cell_lateral[None, :]


def _grid_slope_lines(heights: np.ndarray, chosen: np.ndarray, cell_lateral: np.ndarray,
                      cell_weight: np.ndarray) -> np.ndarray:
    """A height per row and one cross slope for the whole grid, weighted least squares through
    the ``chosen`` cells (a row without any gets the slope through 0)."""
    weight = np.where(chosen, cell_weight, 0.0)
    x = cell_lateral  # broadcast against the rows
    total = weight.sum(axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):  # 0 / 0 in rows without cells: 0
        x_mean = (weight * x).sum(axis=1) / total
        x_mean[np.isnan(x_mean)] = 0.0
        z_mean = (weight * np.where(chosen, heights, 0.0)).sum(axis=1) / total
        z_mean[np.isnan(z_mean)] = 0.0
    dx = np.where(chosen, x - x_mean[:, None], 0.0)
    dz = np.where(chosen, heights - z_mean[:, None], 0.0)
    slope = (weight * dx * dz).sum() / max(float((weight * dx * dx).sum()), 1e-12)
    return (z_mean - slope * x_mean)[:, None] + slope * cell_lateral[None, :]


def row_ground(heights: np.ndarray, usable: np.ndarray, cell_lateral: np.ndarray, refits: int = 2,
               cell_weight: np.ndarray | None = None) -> np.ndarray:
    """Per row, the ground as a straight line across it: first through the lower half of the
    cells, then (``refits`` times) through the half lying lowest relative to that line, which
    drops the windrow's flanks and takes the ground on both sides of it. (rows, cells).

    With ``cell_weight`` the rows share one cross slope, fitted with those weights per cell."""
    def fit(chosen: np.ndarray) -> np.ndarray:
        if cell_weight is None:
            return _row_lines(heights, chosen, cell_lateral)
        return _grid_slope_lines(heights, chosen, cell_lateral, cell_weight)

    # (an empty cell's NaN height fails the comparison; rows without usable cells have a NaN median)
    chosen = usable & (heights <= _row_median(np.where(usable, heights, np.nan))[:, None])
    ground = fit(chosen)
    for _ in range(refits):
        residual = heights - ground
        lowest = usable & (residual <= _row_median(np.where(usable, residual, np.nan))[:, None])
        # the same cells give the same lines again: so would every refit after
        if np.array_equal(lowest, chosen):
            break
        chosen = lowest
        ground = fit(chosen)
    return ground


def _row_median(values: np.ndarray) -> np.ndarray:
    """Median of each row's non-NaN values; NaN for rows that have none (a sort: nanmedian goes
    through masked arrays and costs ten times as much on a grid this small)."""
    ordered = np.sort(values, axis=1)  # NaN sorts last
    valid = values.shape[1] - np.isnan(values).sum(axis=1)
    if values.shape[1] == 0:
        return np.full(values.shape[0], np.nan)
    rows = np.arange(values.shape[0])
    median = 0.5 * (ordered[rows, np.maximum((valid - 1) // 2, 0)] + ordered[rows, np.maximum(valid // 2, 0)])
    return np.where(valid > 0, median, np.nan)


def cell_weights(grid: HeightGrid, settings: DetectorSettings) -> np.ndarray:
    """Each cell's weight in a cross slope the rows share (grid_slope, lidar_rows): the near rows
    weigh most, with more points, and a stereo camera's height noise grows with range^2."""
    return grid.counts / np.maximum(np.abs(settings.row_centres), 1.0)[:, None] ** 4


def ground_lines(grid: HeightGrid, settings: DetectorSettings) -> np.ndarray:
    """The ground as a straight line across each row (see row_ground), (rows, cells)."""
    return row_ground(grid.heights, grid.counts >= settings.min_points_per_cell, cell_centres(settings))


def row_tilts(grid: HeightGrid, ground_line: np.ndarray, settings: DetectorSettings) -> np.ndarray:
    """Per row, its ground line's cross slope minus the mean over the rows, weighted as the
    grid_slope fit weighs them (the near rows most): the ground's roughness, without the
    sensor's own roll. NaN for rows with fewer than two usable cells (no line)."""
    usable = grid.counts >= settings.min_points_per_cell
    if ground_line.shape[1] < 2:
        return np.full(ground_line.shape[0], np.nan)
    slope = (ground_line[:, 1] - ground_line[:, 0]) / settings.lateral_resolution
    lined = usable.sum(axis=1) >= 2
    weight = np.where(lined, np.where(usable, cell_weights(grid, settings), 0.0).sum(axis=1), 0.0)
    if weight.sum() <= 0:
        return np.full(slope.shape, np.nan)
    mean = float((weight * slope).sum() / weight.sum())
    return np.where(lined, slope - mean, np.nan)


def uses_grid_slope(settings: DetectorSettings) -> bool:
    """Whether the height reference is the grid's one cross slope (see grid_slope_ground)."""
    return settings.ground_model in ('grid_slope', 'lidar_rows')


def grid_slope_ground(grid: HeightGrid, settings: DetectorSettings) -> np.ndarray:
    """The ground as a height per row and one cross slope for the grid (see row_ground), (rows, cells)."""
    return row_ground(grid.heights, grid.counts >= settings.min_points_per_cell, cell_centres(settings),
                      cell_weight=cell_weights(grid, settings))


def height_reference(grid: HeightGrid, ground_line: np.ndarray | None, settings: DetectorSettings,
                     lent_tilt: np.ndarray | None = None, slope_ground: np.ndarray | None = None) -> np.ndarray:
    """What a cell's height is taken above, as ``settings.ground_model`` says, (rows, cells):
    none: 0 (heights as they are, the paper); row_line: ``ground_line`` (ground_lines);
    grid_slope: one cross slope for the grid (``slope_ground``: grid_slope_ground, if already at
    hand); lidar_rows: that slope with each row tilted by ``lent_tilt`` (a LiDAR cloud's
    row_tilts; grid_slope without it)."""
    if settings.ground_model == GroundModel.ROW_LINE:
        if ground_line is None:  # the callers make it where the settings use it (uses_ground_line)
            raise ValueError('ground_model row_line needs the ground line')
        return ground_line
    if not uses_grid_slope(settings):
        return np.zeros_like(grid.heights)
    reference = grid_slope_ground(grid, settings) if slope_ground is None else slope_ground
    if settings.ground_model == GroundModel.LIDAR_ROWS and lent_tilt is not None:
        # each row tilted as the LiDAR saw its ground tilt against the mean (a constant per row
        # does not matter: the threshold is per row)
        reference = reference + np.where(np.isnan(lent_tilt), 0.0, lent_tilt)[:, None] * cell_centres(settings)[None, :]
    return reference
