"""The windrow detector on one cloud: height grid, ridges per row and the one followed, row
centroids, the line through them, ridge points.

Reproduces the reference C++ node (Gunreben et al. 2025) step by step, vectorized:
points in the target frame are binned into a (forward row, lateral cell) grid (grid.py); per
row, cells whose height exceeds the row's ``height_threshold_percentile`` pull the
lateral centre towards them with weight (height - threshold); the row centres are
smoothed with a shrinking moving average (fit.py); the ridge points are the highest
``ridge_keep_percent`` of points near each centerline point (DetectorSettings.paper()).

The defaults change what the figures showed to fall short: heights above a ground model
(ground.py), ridges per row (the one followed kept), each ridge's centre from its points in a
symmetric window (``row_centroid: points``) tilted by the ground beside its edges
(``edge_ground_tilt``; centroid.py), and a robust fit of the row centres instead of the
average, which also gives the rows hidden behind a nearer part of the windrow
(``shadow_point_ratio``); on a grid wider than ``line_window``, a second pass over the points near
the first pass's line.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import time
from typing import Callable, MutableMapping

import numpy as np

from windrow_centerline.choices import CenterlineFit, GroundModel, RidgeSelection, RowCentroid
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.centroid import point_centroids
from windrow_centerline.detection.cloud_filter import FilterCounts, filter_region
from windrow_centerline.detection.fit import fit_line
from windrow_centerline.detection.grid import (
    HeightGrid,
    RegionPoints,
    build_grid,
    cell_centres,
    clamped,
    nearest_marked,
    region_points,
)
from windrow_centerline.detection.ground import (
    grid_slope_ground,
    ground_lines,
    height_reference,
    row_tilts,
    uses_grid_slope,
)
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.settings import DetectorSettings

# A row's cells this near its centre [m] are the windrow's crest, this far or further its ground
# (windrows are 1-2 m wide): see shadowed_rows.
_SHADOW_CREST = 0.6
_SHADOW_GROUND = 1.2


@dataclass(frozen=True)
class Detection:
    centerline: Centerline
    ridge_points: np.ndarray  # (P, 3) float32, target frame
    points_in_grid: int
    # per grid row: how much the ground line's cross slope differs from the cloud's mean cross
    # slope (NaN: no line); a LiDAR cloud's lends a stereo cloud the ground's roughness (None:
    # the settings lend none, see lends_ground)
    row_tilt: np.ndarray | None = None
    filtered: FilterCounts | None = None  # what the sensor's cloud filter removed (None: no filter)


@dataclass
class FirstPass:
    """A cloud's first-pass points and grid (grid_key), and the grounds made from them, which
    depend on nothing else but min_points_per_cell: what settings run on one cloud share."""

    region: RegionPoints
    grid: HeightGrid
    filtered: FilterCounts | None
    grounds: dict[tuple[str, int], np.ndarray] = field(default_factory=dict)

    def ground(self, kind: str, settings: DetectorSettings, make: Callable[[HeightGrid, DetectorSettings], np.ndarray]
               ) -> np.ndarray:
        """``make(grid, settings)`` (ground_lines or grid_slope_ground), made once per kind and
        min_points_per_cell."""
        key = (kind, settings.min_points_per_cell)
        if key not in self.grounds:
            ground = make(self.grid, settings)
            ground.flags.writeable = False  # shared: no setting may change it for the next
            self.grounds[key] = ground
        return self.grounds[key]


class _StageClock:
    """Adds the time of each stage to ``timings[stage]`` (milliseconds) when asked to."""

    def __init__(self, timings: MutableMapping[str, float] | None) -> None:
        self.timings = timings
        self.last = time.perf_counter()

    def lap(self, stage: str) -> None:
        if self.timings is None:
            return
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + (now - self.last) * 1e3
        self.last = now


def _ridge_runs(above: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """Label each row's runs of adjacent cells above the threshold. Bridged into one run: a
    single cell below it between two above (a hole in the cloud), and any cells without enough
    points between two above (the crest or a flank in shadow: no evidence of ground between).
    -1 elsewhere; labels count up row by row, near to far, left to right."""
    bridged = above.copy()
    bridged[:, 1:-1] |= above[:, :-2] & above[:, 2:]
    n_cells = above.shape[1]
    left, right = nearest_marked(usable)
    rows = np.arange(above.shape[0])[:, None]
    padded = np.concatenate([above, np.zeros((above.shape[0], 1), dtype=bool)], axis=1)  # index -1 / n: False
    bridged |= ~usable & padded[rows, left] & padded[rows, np.where(right < n_cells, right, -1)]
    starts = bridged.copy()
    starts[:, 1:] &= ~bridged[:, :-1]
    labels = np.cumsum(starts.ravel()).reshape(above.shape) - 1
    return np.where(bridged, labels, -1)


@dataclass(frozen=True)
class RowThresholds:
    """Per row, the height threshold; per cell, whether it lies above it and by how much."""

    threshold: np.ndarray  # (rows,) [m] above the height reference; inf: the row has no usable cell
    above: np.ndarray  # (rows, cells) bool
    weights: np.ndarray  # (rows, cells) [m] relief - threshold where above, else 0


@dataclass(frozen=True)
class RidgeCells:
    """The cells above the thresholds grouped into ridges."""

    labels: np.ndarray  # (rows, cells) the ridge of each cell, -1: none; counting up row by row
    above: np.ndarray  # (rows, cells) the cells above that belong to a ridge
    weights: np.ndarray  # (rows, cells) their weights, 0 elsewhere
    cut_off: np.ndarray | None  # (rows, cells) ridge cells at the grid's sides (ridge_selection all: None)


@dataclass(frozen=True, kw_only=True)
class Ridges:
    """Per ridge (a label of RidgeCells): its row and what was read of it."""

    row: np.ndarray  # grid row
    lateral: np.ndarray  # [m] centroid
    forward: np.ndarray  # [m] where along the row its weight lies
    height: np.ndarray  # [m] weighted mean cell height
    point_count: np.ndarray  # points in its cells above the threshold
    crest: np.ndarray | None  # [m] its highest cell above the row's ground line; None: no ground line
    kept: np.ndarray  # whether it counts as a windrow (weight, crest height, not cut off at a side)


@dataclass(frozen=True)
class ChosenRidges:
    """Per row that has a kept ridge: the one followed and what lies beside it."""

    rows: np.ndarray  # grid rows, near to far
    ridge: np.ndarray  # the chosen ridge's label
    ridge_count: np.ndarray  # how many kept ridges the row has
    neighbour: np.ndarray  # [m] lateral of the nearest other ridge; NaN: none
    neighbours: np.ndarray  # (K, 2) [m] laterals of the next ridge below and above the chosen one; NaN: none


def _row_thresholds(relief: np.ndarray, usable: np.ndarray, percentile: float) -> RowThresholds:
    """Per row, the ``percentile`` of its usable cells' ``relief`` (heights above the reference),
    the cells above it and their weights (relief - threshold); rows without usable cells have
    an infinite threshold and no cell above it."""
    heights = np.where(usable, relief, np.inf)
    n_usable = usable.sum(axis=1)
    ranked = np.sort(heights, axis=1)
    pick = np.minimum((n_usable * percentile).astype(np.int64), n_usable - 1)
    threshold = ranked[np.arange(ranked.shape[0]), np.maximum(pick, 0)]
    above = usable & (n_usable > 0)[:, None] & (heights > threshold[:, None])
    with np.errstate(invalid='ignore'):  # inf - inf in rows without usable cells; masked out
        weights = np.where(above, heights - threshold[:, None], 0.0)
    return RowThresholds(threshold, above, weights)


def _ridge_cells(thresholds: RowThresholds, above_ground: np.ndarray | None, usable: np.ndarray,
                 settings: DetectorSettings) -> RidgeCells:
    """The cells above the row thresholds as ridges: ridge_selection all (the paper) labels each
    row's cells as one ridge; nearest labels each run of them (_ridge_runs), keeps only the cells
    that stand out of the ground and their flanks, and marks the ridge cells at the grid's sides."""
    above, weights = thresholds.above, thresholds.weights
    if settings.ridge_selection == RidgeSelection.ALL:
        return RidgeCells(np.where(above, np.arange(above.shape[0])[:, None], -1), above, weights, None)
    if above_ground is None:  # made where the settings use it (uses_ground_line)
        raise ValueError('ridge_selection nearest needs the ground line')
    # On a wide grid the threshold falls to the ground: a ridge is the cells that stand out
    # of it and one flank cell either side, not the stubble above the row's median next to it.
    core = above & (above_ground >= settings.min_ridge_height / 2)  # NaN (an empty cell) fails
    flank = np.zeros_like(core)
    flank[:, 1:] |= core[:, :-1]
    flank[:, :-1] |= core[:, 1:]
    above = above & (core | flank)
    weights = np.where(above, weights, 0.0)
    # a ridge still 60 % of its crest high at the grid's side is cut off there: its centroid
    # lies inward of the windrow's centre (a windrow leaving the grid in a turn): not used
    edge = np.zeros_like(core)
    edge[:, [0, -2, -1]] = True  # the last column only takes points on the bound itself
    return RidgeCells(_ridge_runs(above, usable), above, weights, above & edge)


def _ridges(grid: HeightGrid, cells: RidgeCells, above_ground: np.ndarray | None, cell_lateral: np.ndarray,
            settings: DetectorSettings) -> Ridges:
    """Each ridge's cell-weighted centroid, height and forward position, its crest, and whether it counts."""
    labels, above = cells.labels, cells.above
    inside = labels >= 0
    label = labels[inside]
    n_labels = int(label.max()) + 1 if label.size else 0
    cell_weight = cells.weights[inside]

    def per_ridge(values: np.ndarray) -> np.ndarray:
        return np.bincount(label, weights=values, minlength=n_labels)

    weight_sum = per_ridge(cell_weight)
    ridge_row = np.full(n_labels, -1, dtype=np.int64)
    ridge_row[label] = inside.nonzero()[0]
    crest = None
    if above_ground is not None:
        crest = np.full(n_labels, -np.inf)
        np.maximum.at(crest, label, np.where(above[inside], above_ground[inside], -np.inf))
    kept = weight_sum > 0
    if settings.min_ridge_height > 0 and crest is not None:  # a crest height needs the ground line
        kept &= crest >= settings.min_ridge_height
    if cells.cut_off is not None and above_ground is not None and crest is not None:
        at_side = np.full(n_labels, -np.inf)
        np.maximum.at(at_side, label, np.where(cells.cut_off[inside], above_ground[inside], -np.inf))
        kept &= ~(at_side > 0.6 * crest)
    with np.errstate(invalid='ignore', divide='ignore'):
        lateral = per_ridge(cell_weight * cell_lateral[inside.nonzero()[1]]) / weight_sum
        height = per_ridge(cell_weight * np.where(above, grid.heights, 0.0)[inside]) / weight_sum
        forward = per_ridge(cell_weight * np.where(above, grid.forward_mean, 0.0)[inside]) / weight_sum
    point_count = per_ridge(np.where(above, grid.counts, 0)[inside].astype(np.float64))
    return Ridges(row=ridge_row, lateral=lateral, forward=forward, height=height, point_count=point_count, crest=crest, kept=kept)


def _nearest_ridges(ridges: Ridges, prior: np.ndarray | None, n_rows: int) -> ChosenRidges:
    """Of the kept ridges, per row that has one: the ridge nearest ``prior`` (NaN or None: the
    vehicle's centre), how many the row has, the nearest other one and the ones either side."""
    kept = ridges.kept.nonzero()[0]
    ridge_row, ridge_lateral = ridges.row, ridges.lateral
    rows_of_kept = ridge_row[kept]
    if prior is None:
        wanted = np.zeros(n_rows)
    else:
        wanted = np.asarray(prior, dtype=np.float64)
        wanted = np.where(np.isnan(wanted), 0.0, wanted)
    distance = np.abs(ridge_lateral[kept] - wanted[rows_of_kept])
    order = np.lexsort((distance, rows_of_kept))
    # each row's run in the sorted order (np.unique's wrapper costs more than this)
    sorted_rows = rows_of_kept[order]
    starts = np.ones(sorted_rows.size, dtype=bool)
    starts[1:] = sorted_rows[1:] != sorted_rows[:-1]
    first = starts.nonzero()[0]
    rows = sorted_rows[first]
    ridge_count = np.diff(np.append(first, sorted_rows.size))
    # the nearest other ridge of each row: a neighbouring windrow, reported, never followed
    neighbour = np.full(rows.size, np.nan)
    has_second = ridge_count > 1
    neighbour[has_second] = ridge_lateral[kept[order[first[has_second] + 1]]]
    # the ridges beside the chosen one on either side: the windrows a switch may move to
    lateral_of_kept = ridge_lateral[kept]
    across = np.lexsort((lateral_of_kept, rows_of_kept))
    position = np.empty(across.size, dtype=np.int64)
    position[across] = np.arange(across.size)
    at = position[order[first]]
    sides = np.full((rows.size, 2), np.nan)
    for column, step in ((0, -1), (1, 1)):
        beside = np.clip(at + step, 0, max(across.size - 1, 0))
        same_row = (at + step >= 0) & (at + step < across.size) & (rows_of_kept[across[beside]] == rows)
        sides[same_row, column] = lateral_of_kept[across[beside[same_row]]]
    return ChosenRidges(rows, kept[order[first]], ridge_count, neighbour, sides)


def row_centroids(grid: HeightGrid, settings: DetectorSettings,
                  prior: np.ndarray | None = None, region: RegionPoints | None = None,
                  ground_line: np.ndarray | None = None, lent_tilt: np.ndarray | None = None,
                  slope_ground: np.ndarray | None = None) -> Centerline:
    """Per forward row: height-weighted lateral centroid of the cells above the row threshold
    (row_centroid cells), or of their points (points; needs ``region``, the grid's points).

    ridge_selection all (the paper): one centroid of all those cells. nearest: each run of
    adjacent cells is a ridge of its own, and the row keeps the one nearest ``prior`` (the
    lateral position per row of the line being followed; NaN or None: the vehicle's centre).
    Ridges whose crest is less than min_ridge_height above the row's ground line are dropped.
    ``ground_line``: ground_lines(grid, settings), if already at hand (only made where the
    settings use it, see uses_ground_line; without it there is no crest). ``lent_tilt``: for
    ground_model lidar_rows, another (LiDAR) cloud's Detection.row_tilt. ``slope_ground``:
    grid_slope_ground(grid, settings), if already at hand.
    """
    usable = grid.counts >= settings.min_points_per_cell
    cell_lateral = cell_centres(settings)
    # The ground line across each row: the reference for the crest height whatever ground_model
    # says, so a cross slope is not taken for a ridge.
    if ground_line is None and uses_ground_line(settings):
        ground_line = ground_lines(grid, settings)
    above_ground = None if ground_line is None else grid.heights - ground_line
    reference = height_reference(grid, ground_line, settings, lent_tilt, slope_ground)
    thresholds = _row_thresholds(grid.heights - reference, usable, settings.height_threshold_percentile)
    cells = _ridge_cells(thresholds, above_ground, usable, settings)
    ridges = _ridges(grid, cells, above_ground, cell_lateral, settings)
    from_points = settings.row_centroid == RowCentroid.POINTS and region is not None
    if from_points and region is not None:
        lateral, point_forward = point_centroids(region, grid, cells.labels, reference, thresholds.threshold,
                                                 cell_lateral, ridges.lateral, settings)
        ridges = replace(ridges, lateral=lateral, forward=np.where(np.isnan(point_forward), ridges.forward,
                                                                   point_forward))
    chosen = _nearest_ridges(ridges, prior, usable.shape[0])
    if chosen.rows.size < settings.min_line_rows:
        return Centerline.empty(settings.forward_axis)
    return _centerline_of(grid, ridges, chosen, cell_lateral, from_points, settings)


def _centerline_of(grid: HeightGrid, ridges: Ridges, chosen: ChosenRidges, cell_lateral: np.ndarray,
                   from_points: bool, settings: DetectorSettings) -> Centerline:
    """The chosen ridges as the cloud's centerline (not yet fitted)."""
    rows, ridge = chosen.rows, chosen.ridge
    lateral = ridges.lateral[ridge]
    # a row's points are not spread evenly along it (rings, range, shadow): its centre is read
    # where they lie, not at the row's middle (the paper's cells keep the middle)
    forward = ridges.forward[ridge] if from_points else settings.row_centres[rows]
    # only a fit has something better to give a shadowed row (the moving average is the paper's)
    shadow_ratio = 0.0 if settings.centerline_fit == CenterlineFit.MOVING_AVERAGE else settings.shadow_point_ratio
    shadowed = shadowed_rows(grid.counts[rows], lateral, cell_lateral, shadow_ratio, settings.min_points_per_cell)
    return Centerline(rows=rows, forward=forward, lateral=lateral, height=ridges.height[ridge], lateral_raw=lateral,
                      forward_axis=settings.forward_axis, forward_raw=ridges.forward[ridge],
                      point_count=ridges.point_count[ridge], crest=None if ridges.crest is None else ridges.crest[ridge],
                      ridge_count=chosen.ridge_count, neighbour=chosen.neighbour, shadowed=shadowed,
                      neighbours=chosen.neighbours)


def shadowed_rows(row_counts: np.ndarray, lateral: np.ndarray, cell_lateral: np.ndarray, ratio: float,
                  min_points: int = 1) -> np.ndarray:
    """Per row (``row_counts``: its cells' point counts; ``lateral``: its centre), whether its
    cells within _SHADOW_CREST of the centre hold, per cell, fewer than ``ratio`` times the
    points of its cells _SHADOW_GROUND or further out that have ``min_points`` (cells outside
    the sensor's view do not count as ground). A windrow faces the sensor and gets more
    points than the ground beside it; far fewer means a nearer, taller part hides it, and the
    centroid is only the edges that show past that part (0: never)."""
    if ratio <= 0 or row_counts.size == 0:
        return np.zeros(lateral.shape, dtype=bool)
    distance = np.abs(cell_lateral[None, :] - lateral[:, None])
    crest, ground = distance <= _SHADOW_CREST, (distance >= _SHADOW_GROUND) & (row_counts >= min_points)
    with np.errstate(invalid='ignore', divide='ignore'):
        crest_mean = np.where(crest, row_counts, 0).sum(axis=1) / crest.sum(axis=1)
        ground_mean = np.where(ground, row_counts, 0).sum(axis=1) / ground.sum(axis=1)
    return (ground_mean > 0) & (crest_mean < ratio * ground_mean)  # NaN (no such cells) compares False


def _ridge_z_floors(region: RegionPoints, grid: HeightGrid, centerline: Centerline,
                    settings: DetectorSettings) -> np.ndarray:
    """Per centerline point, the height a point must reach to be a ridge point: the
    ridge_keep_percent-th highest of its cell's points (inf off the grid or in an empty cell)."""
    n_lateral, n_forward = settings.lateral_cells, settings.forward_cells
    cell_lateral = np.trunc((centerline.lateral - settings.lateral_min) / settings.lateral_resolution)
    cell_forward = np.trunc((centerline.forward - settings.forward_min) / settings.forward_resolution)
    on_grid = (cell_lateral >= 0) & (cell_lateral < n_lateral) & (cell_forward >= 0) & (cell_forward < n_forward)
    line_cell = np.where(on_grid, cell_forward * n_lateral + cell_lateral, -1).astype(np.int64)
    height32 = region.points[:, 2]
    # z threshold per centerline point: the k-th highest z in its cell, from the points of those
    # cells sorted by cell and height (index -1, outside the grid, is the table's last entry)
    wanted = np.zeros(n_lateral * n_forward + 1, dtype=bool)
    wanted[line_cell[on_grid]] = True
    member = wanted[grid.cell_of_point].nonzero()[0]
    member_cell = grid.cell_of_point[member]
    member_height = height32[member]
    order = np.lexsort((member_height, member_cell))
    sorted_cell, sorted_height = member_cell[order], member_height[order]
    first = np.searchsorted(sorted_cell, line_cell, 'left')
    last = np.searchsorted(sorted_cell, line_cell, 'right')
    n = last - first
    keep = clamped((n * settings.ridge_keep_percent / 100.0).astype(np.int64), 1, n)
    found = on_grid & (n > 0)
    z_floor = np.full(len(centerline), np.inf, dtype=np.float32)
    z_floor[found] = sorted_height[(last - keep)[found]]
    return z_floor


def find_ridge_points(
    region: RegionPoints, grid: HeightGrid, centerline: Centerline, settings: DetectorSettings
) -> np.ndarray:
    """Points within ridge_radius (in the ground plane) of a centerline point and at least as
    high as the ridge_keep_percent highest points of the cell under it.

    Like the reference, a point near two centerline points is listed under both.
    """
    if len(centerline) == 0 or region.points.shape[0] == 0:
        return np.empty((0, 3), dtype=np.float32)
    n_forward = settings.forward_cells
    height32 = region.points[:, 2]
    z_floor = _ridge_z_floors(region, grid, centerline, settings)
    # A centerline point lies in its row (at its middle, or where the row's points lie), so a
    # point can only be near those of its own row and, within half a row of radius, of the row
    # beside its nearer end; the radius reaches 0.7 rows on square cells: both rows beside it.
    radius = settings.ridge_radius
    # only points as high as the lowest threshold and laterally within reach of the line can be
    # ridge points: the rest (the ground, most of the grid) is not looked at again
    lowest, highest = centerline.lateral.min(), centerline.lateral.max()
    reach = np.abs(region.lateral - 0.5 * (lowest + highest)) <= 0.5 * (highest - lowest) + radius + 1e-9
    reach &= height32 >= z_floor.min()
    near = reach.nonzero()[0]
    lateral, forward = region.lateral[near], region.forward[near]
    row_of = np.full(n_forward + 2, -1, dtype=np.int64)
    row_of[centerline.rows + 1] = np.arange(len(centerline))
    position = (forward - settings.forward_min) / settings.forward_resolution
    own = clamped(np.floor(position), -1, n_forward).astype(np.int64)
    candidates: tuple[np.ndarray, ...]
    if radius <= 0.5 * settings.forward_resolution:
        candidates = (own, np.where(position - own >= 0.5, own + 1, own - 1))
    else:
        candidates = (own - 1, own, own + 1)
    chosen_point, chosen_line = [], []
    for candidate_row in candidates:
        line = row_of[clamped(candidate_row, -1, n_forward) + 1]
        has_line = (line >= 0).nonzero()[0]
        line = line[has_line]
        d_lateral = lateral[has_line] - centerline.lateral[line]
        d_forward = forward[has_line] - centerline.forward[line]
        hit = (np.sqrt(d_lateral * d_lateral + d_forward * d_forward) <= radius) & (
            height32[near[has_line]] >= z_floor[line]
        )
        chosen_point.append(near[has_line[hit]])
        chosen_line.append(line[hit])
    point_index = np.concatenate(chosen_point)
    line_index = np.concatenate(chosen_line)
    order = np.lexsort((point_index, line_index))  # by centerline point, then cloud order
    return region.points[point_index[order]]


def detect(
    points: np.ndarray,
    transform: RigidTransform,
    settings: DetectorSettings,
    timings: MutableMapping[str, float] | None = None,
    *,
    with_ridge: bool = True,
    prior: np.ndarray | None = None,
    lent_tilt: np.ndarray | None = None,
    grids: MutableMapping[tuple, FirstPass] | None = None,
    alpha: np.ndarray | None = None,
) -> Detection:
    """The whole detector on one cloud's (..., 3) sensor-frame points.

    ``timings``, when given, gets the milliseconds of each stage added under
    'transform', 'filter' (with a cloud_filter), 'grid', 'centroid', 'ridge'. ``prior``: the
    followed line's lateral position per grid row (see row_centroids). ``lent_tilt``: a LiDAR
    cloud's row_tilt, for ground_model lidar_rows (see GroundLender). ``grids``: the first
    pass of this cloud by grid_key (its points, grid and grounds), shared by several settings
    run on it (filled as they are made). ``alpha``: the cloud's colour alpha per point (io.cloud.alpha_view),
    for the settings' cloud_filter.
    """
    clock = _StageClock(timings)
    first_pass = _first_pass(points, transform, settings, clock, grids, alpha)
    clock.lap('grid')
    region, grid = first_pass.region, first_pass.grid
    ground_line, centerline = _line_of(grid, region, first_pass, settings, prior, lent_tilt)
    # a grid wider than line_window: again, over the points near that line (each row's ground
    # from beside the windrow, see points_near_line)
    if 0 < settings.line_window < settings.lateral_max - settings.lateral_min and len(centerline):
        first = centerline
        region = points_near_line(region, first, settings.line_window / 2)
        grid = build_grid(region, settings)
        ground_line, centerline = _line_of(grid, region, None, settings, prior, lent_tilt)
        centerline = with_neighbours(centerline, first)
    # only a LiDAR cloud's tilts are lent, and only to a stereo ground_model lidar_rows
    tilt = row_tilts(grid, ground_line, settings) if ground_line is not None and lends_ground(settings) else None
    clock.lap('centroid')
    ridge = find_ridge_points(region, grid, centerline, settings) if with_ridge else np.empty((0, 3), np.float32)
    clock.lap('ridge')
    return Detection(centerline, ridge, first_pass.grid.points_in_grid, tilt, first_pass.filtered)


def _first_pass(points: np.ndarray, transform: RigidTransform, settings: DetectorSettings, clock: _StageClock,
                grids: MutableMapping[tuple, FirstPass] | None, alpha: np.ndarray | None) -> FirstPass:
    """The cloud's points near the grid (filtered by the settings' cloud_filter) and their grid,
    shared through ``grids`` by settings equal in them (grid_key)."""
    key = grid_key(settings)
    if grids is not None and key in grids:
        return grids[key]
    cloud_filter = settings.cloud_filter
    region = region_points(points, transform, settings, with_index=cloud_filter is not None and alpha is not None)
    clock.lap('transform')
    filtered = None
    if cloud_filter is not None:
        region, filtered = filter_region(region, cloud_filter, transform,
                                         (settings.lateral_axis_index, settings.forward_axis_index), alpha)
        clock.lap('filter')
    first_pass = FirstPass(region, build_grid(region, settings), filtered)
    if grids is not None:
        grids[key] = first_pass
    return first_pass


def _line_of(grid: HeightGrid, region: RegionPoints, shared: FirstPass | None, settings: DetectorSettings,
             prior: np.ndarray | None, lent_tilt: np.ndarray | None) -> tuple[np.ndarray | None, Centerline]:
    """The ground line and the fitted line of one pass (``shared``: the first pass, whose grounds
    other settings may have made already)."""
    def ground(kind: str, make: Callable[[HeightGrid, DetectorSettings], np.ndarray]) -> np.ndarray:
        return make(grid, settings) if shared is None else shared.ground(kind, settings, make)

    ground_line = ground('line', ground_lines) if uses_ground_line(settings) else None
    slope_ground = ground('slope', grid_slope_ground) if uses_grid_slope(settings) else None
    return ground_line, fit_line(row_centroids(grid, settings, prior, region, ground_line, lent_tilt, slope_ground),
                                 settings)


def uses_ground_line(settings: DetectorSettings) -> bool:
    """Whether the settings need each row's ground line: as the height reference, to tell a ridge
    from the ground, for the crest height, or for the row tilts a LiDAR lends. The paper's do not
    (its crest is then not measured)."""
    return (settings.ground_model == GroundModel.ROW_LINE or settings.ridge_selection == RidgeSelection.NEAREST
            or settings.min_ridge_height > 0 or lends_ground(settings))


def lends_ground(settings: DetectorSettings) -> bool:
    """Whether a LiDAR cloud's row tilts may be lent (a stereo ground_model lidar_rows)."""
    return GroundModel.LIDAR_ROWS in (settings.ground_model, settings.stereo_ground_model)


def grid_key(settings: DetectorSettings) -> tuple:
    """What the first pass's points and grid depend on: settings equal in it share them."""
    return (settings.x_min, settings.x_max, settings.y_min, settings.y_max, settings.x_grid_resolution,
            settings.y_grid_resolution, settings.forward_axis, settings.use_median, settings.cloud_filter)


def points_near_line(region: RegionPoints, line: Centerline, half_width: float) -> RegionPoints:
    """The points within ``half_width`` (laterally) of ``line``, straight between its points and
    level beyond its ends: on a wide grid, the windrow with the ground beside it. Each row's
    ground line and threshold then come from there: ground metres away, on an uneven field,
    lies higher or lower and tilts otherwise than the ground under the windrow."""
    centre = np.interp(region.forward, line.forward, line.lateral)
    keep = np.abs(region.lateral - centre) <= half_width
    return region.subset(keep)


def with_neighbours(line: Centerline, first: Centerline) -> Centerline:
    """``line`` (a pass near ``first``) with the ridges and neighbours each row had in ``first``,
    which saw the whole grid: a neighbouring windrow lies outside the second pass's points."""
    if (len(first) == 0 or first.ridge_count is None or first.neighbour is None or line.ridge_count is None
            or line.neighbour is None):
        return line
    at = np.minimum(np.searchsorted(first.rows, line.rows), len(first) - 1)
    found = first.rows[at] == line.rows
    sides = line.neighbours
    if first.neighbours is not None and sides is not None:
        sides = np.where(found[:, None], first.neighbours[at], sides)
    return replace(line, ridge_count=np.where(found, first.ridge_count[at], line.ridge_count),
                   neighbour=np.where(found, first.neighbour[at], line.neighbour), neighbours=sides)
