"""A ridge's centre from its points (row_centroid points): strips weighted by their height
above the ground and the row threshold, hidden strips filled across, a window symmetric about
the centre, and the tilt of the ground just outside the ridge's edges (edge_ground_tilt)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from windrow_centerline.detection.grid import HeightGrid, RegionPoints, clamped, grown_labels, nearest_marked
from windrow_centerline.settings import DetectorSettings

# Lateral strips per cell in the points centroid (see point_centroids).
_STRIPS_PER_CELL = 2
# Width [m] of the bins the points centroid's window passes run over.
_BIN_WIDTH = 0.01
# The ground beside a ridge's edges (edge_ground_tilt, see _edge_tilts): strips [m] the edges are
# looked for in; a strip this far [m] above the row threshold or more is still hay (stubble and
# sensor noise stay within about 2 cm); strips of ground read each side.
_EDGE_STRIP = 0.1
_EDGE_LEVEL = 0.02
_EDGE_BAND = 2
# A side whose lowest strip lies more than this [m] below the row's ground line shows that the
# line was lifted (a windrow wider than half the grid puts its flanks among the row's lower
# cells): there the edge is looked for _EDGE_LEVEL above that side's lowest strip instead.
_EDGE_LIFTED_LINE = 0.07
# The two grounds at least this far apart [m] (windrows are 1-2 m wide: nearer, the "edges" are a
# low spot inside one), and a tilt of at most this (ground beside a windrow is not steeper).
_EDGE_MIN_WIDTH = 0.8
_EDGE_MAX_TILT = 0.15
# A section of width W and height H leans by about W^2 / (8 H) per unit of tilt; the windrows
# measured lean by up to 2 m per unit (1.5 m wide, 0.2 m above the threshold). A tilt that moves
# a centre further than this [m per unit] has found a row seen in part (measured: 3.9).
_EDGE_MAX_LEAN = 2.5


@dataclass(frozen=True)
class RidgeExtents:
    """Per ridge label, the cells its points centroid may use and the lateral interval they span."""

    labels: np.ndarray  # (rows, cells) each cell's ridge: its own cells, the sparse cells beside, one more each side
    low: np.ndarray  # (labels,) [m] the extent's lateral bounds
    high: np.ndarray


@dataclass(frozen=True)
class RidgePoints:
    """Points of the ridges' extents (as arrays over the points): each one's ridge label, grid
    row, lateral [m], forward [m] and relief [m] (height above the row's ground reference)."""

    label: np.ndarray
    row: np.ndarray
    lateral: np.ndarray
    forward: np.ndarray
    relief: np.ndarray

    def take(self, keep: np.ndarray) -> RidgePoints:
        return RidgePoints(self.label[keep], self.row[keep], self.lateral[keep], self.forward[keep], self.relief[keep])


def point_centroids(region: RegionPoints, grid: HeightGrid, labels: np.ndarray, reference: np.ndarray,
                    threshold: np.ndarray, cell_lateral: np.ndarray, start: np.ndarray,
                    settings: DetectorSettings, passes: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """(lateral, forward) per ridge label from its points (row_centroid points).

    The ridge's extent is its cells, the sparse (shadowed) cells beside them and one cell more
    either side. Each point there weighs its height above the ground reference and the row
    threshold, shared with the other points of its strip (half a cell wide). The first pass
    takes the whole extent; each further pass only the points within a window about the last
    centre as wide as the extent allows on its nearer side, so the window is symmetric about the
    centre: a symmetric section then gives its centre wherever the cells cut it. With
    ``edge_ground_tilt`` the heights are then tilted by the ground just outside the ridge's
    edges (see _edge_tilts, which also reads the next cell out) and the passes run again.
    ``start``: the cell-level centroids, kept for ridges without weight (forward: NaN for those).
    """
    lateral, forward = start.copy(), np.full(start.size, np.nan)
    extents = ridge_extents(labels, grid, cell_lateral, start.size, settings)
    # the points of the extent and, for the ground beside the edges, of one cell more
    reach = grown_labels(extents.labels) if settings.edge_ground_tilt else extents.labels
    beside, in_extent = _points_of(region, grid, reach, extents.labels, reference, cell_lateral, settings)
    if beside.label.size == 0:
        return lateral, forward
    points = beside.take(in_extent)
    windows = _SymmetricWindows(points, threshold, start, extents, settings, passes)
    lateral, forward = windows.centres(points.relief)
    if not settings.edge_ground_tilt:
        return lateral, forward
    tilt = _edge_tilts(beside.relief - threshold[beside.row], beside.lateral, beside.label, lateral, settings)
    if not np.any(tilt != 0.0):
        return lateral, forward
    tilted, tilted_forward = windows.centres(points.relief - tilt[points.label] * (points.lateral - lateral[points.label]))
    # a centre the tilt moves further than a windrow's section leans (_EDGE_MAX_LEAN) is not a
    # whole section seen (a low, flat or half-hidden row): it keeps the untilted centre
    leans = np.abs(tilted - lateral) <= _EDGE_MAX_LEAN * np.abs(tilt) + 1e-3
    return np.where(leans, tilted, lateral), np.where(leans, tilted_forward, forward)


def ridge_extents(labels: np.ndarray, grid: HeightGrid, cell_lateral: np.ndarray, n_labels: int,
                  settings: DetectorSettings) -> RidgeExtents:
    """Each ridge's extent: its cells, the sparse cells up to where the ground shows, one more each side."""
    n_rows, n_cells = labels.shape
    # each sparse cell takes the label of the nearest cell with points enough or a label, left
    # first, then right: a ridge's extent reaches through shadow up to where the ground shows
    decided = (labels >= 0) | (grid.counts >= settings.min_points_per_cell)
    rows = np.arange(n_rows)[:, None]
    left, right = nearest_marked(decided)
    padded = np.concatenate([labels, np.full((n_rows, 1), -1, dtype=labels.dtype)], axis=1)
    extended = np.where(decided, labels, padded[rows, left])
    extended = np.where(extended >= 0, extended, padded[rows, np.where(right < n_cells, right, -1)])
    # and one cell more either side: a flank whose cell mean fell below the threshold still has
    # points above it, and the window must not end where the cells happen to
    extended = grown_labels(extended)
    flat = extended.ravel()
    on = flat >= 0
    half = settings.lateral_resolution / 2
    low = np.full(n_labels, np.inf)
    high = np.full(n_labels, -np.inf)
    column_lateral = cell_lateral[on.nonzero()[0] % n_cells]
    np.minimum.at(low, flat[on], column_lateral - half)
    np.maximum.at(high, flat[on], column_lateral + half)
    return RidgeExtents(extended, low, high)


def _points_of(region: RegionPoints, grid: HeightGrid, reach: np.ndarray, extent: np.ndarray, reference: np.ndarray,
               cell_lateral: np.ndarray, settings: DetectorSettings) -> tuple[RidgePoints, np.ndarray]:
    """The points of the cells labelled in ``reach`` (the extents, or one cell more), and which
    of them lie in ``extent``."""
    n_rows, n_cells = reach.shape
    point = (grid.cell_of_point >= 0).nonzero()[0]
    cell = grid.cell_of_point[point]
    label = reach.ravel()[cell]
    point, cell, label = point[label >= 0], cell[label >= 0], label[label >= 0]
    row, column = np.divmod(cell, n_cells)
    x = region.lateral[point]
    # the reference is a straight line across each row: read it at the point, not the cell centre
    cross_slope = (reference[:, 1] - reference[:, 0]) / settings.lateral_resolution if n_cells > 1 else np.zeros(n_rows)
    relief = region.height[point] - reference[row, column] - cross_slope[row] * (x - cell_lateral[column])
    return RidgePoints(label, row, x, region.forward[point], relief), extent.ravel()[cell] >= 0


class _SymmetricWindows:
    """The window passes of point_centroids over one set of points, for any relief of them."""

    def __init__(self, points: RidgePoints, threshold: np.ndarray, start: np.ndarray, extents: RidgeExtents,
                 settings: DetectorSettings, passes: int) -> None:
        self.points, self.threshold, self.start, self.extents = points, threshold, start, extents
        self.settings, self.passes = settings, passes
        n_labels, n_cells = start.size, extents.labels.shape[1]
        # a strip counts once however densely the sensor sampled it (range, shadow): the sampling
        # pattern does not move the centre
        self.strip_width = settings.lateral_resolution / _STRIPS_PER_CELL
        self.n_strips = n_cells * _STRIPS_PER_CELL
        strip = clamped(((points.lateral - settings.lateral_min) / self.strip_width).astype(np.int64), 0,
                        self.n_strips - 1)
        self.key = points.label * self.n_strips + strip
        self.count = np.bincount(self.key, minlength=n_labels * self.n_strips)
        # the passes run over 1 cm bins of the weighted points (their weighted mean lateral decides
        # whether a bin is in the window), not over every point: the ZED puts tens of thousands there
        self.n_bins = int(np.ceil((settings.lateral_max - settings.lateral_min) / _BIN_WIDTH)) + 2
        self.bin_key = points.label * self.n_bins + clamped(
            ((points.lateral - settings.lateral_min) / _BIN_WIDTH).astype(np.int64), 0, self.n_bins - 1)

    def _bin_sums(self, relief: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per occupied bin and interpolated hole: its label and the four sums a pass takes
        (weight, weight * lateral, weight seen, weight seen * forward; forward: points seen only)."""
        points, n_labels, n_bins = self.points, self.start.size, self.n_bins
        weight = np.maximum(relief - self.threshold[points.row], 0.0) / self.count[self.key]
        weight[~(weight < np.inf)] = 0.0  # NaN and inf (rows without a threshold) weigh nothing
        # a strip without points between two with points (the flank behind a nearer part of the
        # windrow, a crest in shadow) counts with the height interpolated across the hole, at its
        # centre; else the visible side alone would pull the centre over
        with np.errstate(invalid='ignore', divide='ignore'):
            strip_relief = (np.bincount(self.key, weights=relief, minlength=n_labels * self.n_strips)
                            / self.count).reshape(n_labels, -1)
        hole_x, hole_label, hole_weight = _interpolated_holes(strip_relief, self.threshold, points.label, points.row,
                                                              self.settings, self.strip_width)
        size = n_labels * n_bins
        seen_weight = np.bincount(self.bin_key, weights=weight, minlength=size)
        seen_x = np.bincount(self.bin_key, weights=weight * points.lateral, minlength=size)
        seen_y = np.bincount(self.bin_key, weights=weight * points.forward, minlength=size)
        occupied = (seen_weight > 0).nonzero()[0]
        bin_label = np.concatenate([occupied // n_bins, hole_label])
        sums = np.empty((4, bin_label.size))
        sums[0] = np.concatenate([seen_weight[occupied], hole_weight])
        sums[1] = np.concatenate([seen_x[occupied], hole_weight * hole_x])
        sums[2, :occupied.size], sums[2, occupied.size:] = sums[0, :occupied.size], 0.0
        sums[3, :occupied.size], sums[3, occupied.size:] = seen_y[occupied], 0.0
        return bin_label, sums

    def centres(self, relief: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lateral, forward) per label with the points' heights ``relief``."""
        n_labels, low, high = self.start.size, self.extents.low, self.extents.high
        bin_label, sums = self._bin_sums(relief)
        # the four sums per label in one bincount keyed (sum, label)
        sum_key = (bin_label + np.arange(0, 4 * n_labels, n_labels)[:, None]).ravel()
        with np.errstate(invalid='ignore', divide='ignore'):
            bin_x = sums[1] / sums[0]
        found = np.empty((2, n_labels))  # (centre, along)
        found[0], found[1] = self.start, np.nan
        reach = np.full(n_labels, np.inf)  # the first pass takes the whole extent
        for done in range(self.passes):
            inside = np.abs(bin_x - found[0][bin_label]) <= reach[bin_label]
            # (the sums are finite: a product with the mask is np.where's answer at a fifth of its cost)
            per_label = np.bincount(sum_key, weights=(sums * inside).ravel(), minlength=4 * n_labels).reshape(4, n_labels)
            weighed = per_label[0::2] > 0  # (total, seen total) > 0
            last = found
            found = np.where(weighed, per_label[1::2] / np.where(weighed, per_label[0::2], 1.0), found)
            # a pass that repeats the last one's centres takes the same window again: the rest would too
            if done and np.array_equal(found, last, equal_nan=True):
                break
            reach = np.minimum(found[0] - low, high - found[0])
        centre, along = found
        return centre, along


def _edge_tilts(relief: np.ndarray, x: np.ndarray, label: np.ndarray, centre: np.ndarray,
                settings: DetectorSettings) -> np.ndarray:
    """Per ridge label, the cross slope of the ground just outside its two edges, against the
    row's ground line; 0 where that ground does not show on both sides.

    ``relief``: the points' heights above the ground line and the row threshold. Walking out
    from the centre in _EDGE_STRIP strips, an edge is the first strip whose mean is below
    _EDGE_LEVEL (above that side's lowest strip where the line was lifted, _EDGE_LIFTED_LINE;
    empty strips are walked through: shadow); the ground is the _EDGE_BAND strips after the next
    one, each with points. The slope runs between the two grounds' mean points."""
    n_labels = centre.size
    n_fine = int(np.ceil((settings.lateral_max - settings.lateral_min) / _EDGE_STRIP)) + 1
    key = label * n_fine + clamped(((x - settings.lateral_min) / _EDGE_STRIP).astype(np.int64), 0, n_fine - 1)
    shape = (n_labels, n_fine)
    count = np.bincount(key, minlength=n_labels * n_fine).reshape(shape)
    relief_sum = np.bincount(key, weights=relief, minlength=n_labels * n_fine).reshape(shape)
    lateral_sum = np.bincount(key, weights=x, minlength=n_labels * n_fine).reshape(shape)
    with np.errstate(invalid='ignore', divide='ignore'):
        mean = relief_sum / count  # NaN where a strip has no points
    strip = np.arange(n_fine)[None, :]
    # (a ridge without weight has no centre: its NaN reads as the grid's side, and no ground is found)
    centre_strip = clamped(((np.where(np.isnan(centre), settings.lateral_min, centre) - settings.lateral_min)
                            / _EDGE_STRIP).astype(np.int64), 0, n_fine - 1)[:, None]
    on_left = strip < centre_strip
    known = np.where(count > 0, mean, np.inf)
    lowest_left = np.where(on_left, known, np.inf).min(axis=1, keepdims=True)
    lowest_right = np.where(on_left, np.inf, known).min(axis=1, keepdims=True)
    lowest = np.where(on_left, lowest_left, lowest_right)
    floor = np.where(lowest < -_EDGE_LIFTED_LINE, lowest, 0.0)
    left, right = nearest_marked(mean < floor + _EDGE_LEVEL)  # NaN (no points) is not below
    ridges = np.arange(n_labels)[:, None]
    # the strip after the edge may still hold the last of the hay: the ground starts one further out
    left_edge, right_edge = left[ridges, centre_strip], right[ridges, centre_strip]
    left_ground = (strip <= left_edge - 1) & (strip > left_edge - 1 - _EDGE_BAND) & (left_edge >= 0)
    right_ground = (strip >= right_edge + 1) & (strip < right_edge + 1 + _EDGE_BAND)

    strip_sums = np.stack([count, lateral_sum, relief_sum])  # (3, labels, strips), all finite
    has_points = count > 0

    def mean_point(ground: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per label: whether its ground has points in every strip, their mean lateral and height."""
        # (a product with the mask: np.where's sums for finite values, the three in one reduction)
        n, lateral_total, relief_total = (strip_sums * ground).sum(axis=2)
        with np.errstate(invalid='ignore', divide='ignore'):
            return (ground & has_points).sum(axis=1) == _EDGE_BAND, lateral_total / n, relief_total / n

    left_ok, left_x, left_z = mean_point(left_ground)
    right_ok, right_x, right_z = mean_point(right_ground)
    with np.errstate(invalid='ignore', divide='ignore'):
        tilt = (right_z - left_z) / (right_x - left_x)
    usable = left_ok & right_ok & (right_x - left_x >= _EDGE_MIN_WIDTH) & (np.abs(tilt) <= _EDGE_MAX_TILT)
    return np.where(usable, tilt, 0.0)


def _interpolated_holes(strip_relief: np.ndarray, threshold: np.ndarray, label: np.ndarray, row: np.ndarray,
                        settings: DetectorSettings, strip_width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lateral, label, weight) of each empty strip lying between two strips with points of the
    same ridge, its height interpolated linearly between them. ``strip_relief``: (labels,
    strips) mean height above the ground reference, NaN where empty."""
    n_labels, n_strips = strip_relief.shape
    filled = ~np.isnan(strip_relief)
    left, right = nearest_marked(filled)
    hole = ~filled & (left >= 0) & (right < n_strips)
    ridge, strip = np.nonzero(hole)
    if ridge.size == 0:
        return np.empty(0), np.empty(0, dtype=np.int64), np.empty(0)
    lo, hi = left[ridge, strip], right[ridge, strip]
    share = (strip - lo) / (hi - lo)
    relief = strip_relief[ridge, lo] * (1 - share) + strip_relief[ridge, hi] * share
    label_row = np.zeros(n_labels, dtype=np.int64)
    label_row[label] = row
    weight = np.maximum(relief - threshold[label_row[ridge]], 0.0)
    return settings.lateral_min + (strip + 0.5) * strip_width, ridge, weight
