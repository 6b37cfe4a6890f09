"""A literal, loop-by-loop port of the reference C++ node's processing (test oracle only).

windrow_centerline_centroid_node.cpp (Gunreben et al.): buildHeightGrid,
findWeightedCentroidCenterline, smoothCenterline, extractRidgePoints, with the same
integer casts, clamping, inclusive bounds and float/double mix. Slow on purpose:
it is the specification the vectorized detector is checked against.
"""

from __future__ import annotations

import math

import numpy as np


def reference_centerline(points_target: np.ndarray, p: dict) -> tuple[list[tuple[float, float, float]], list]:
    """points_target: (N, 3) float32 already in the target frame (x lateral, y forward).

    Returns (centerline [(x, y, z)], ridge points [(x, y, z)]).
    """
    x_cells = int((p['x_max'] - p['x_min']) / p['x_grid_resolution']) + 1
    y_cells = int((p['y_max'] - p['y_min']) / p['y_grid_resolution']) + 1
    grid = [[[] for _ in range(y_cells)] for _ in range(x_cells)]
    for px, py, pz in points_target.tolist():
        if math.isnan(px) or math.isnan(py):
            continue
        if px < p['x_min'] or px > p['x_max'] or py < p['y_min'] or py > p['y_max']:
            continue
        xi = int((px - p['x_min']) / p['x_grid_resolution'])
        yi = int((py - p['y_min']) / p['y_grid_resolution'])
        xi = max(0, min(xi, x_cells - 1))
        yi = max(0, min(yi, y_cells - 1))
        grid[xi][yi].append(pz)

    def cell_height(values: list) -> float:
        if p['use_median']:
            s = sorted(values)
            n = len(s)
            if n % 2 == 0:
                return float(np.float32(s[n // 2 - 1]) + np.float32(s[n // 2])) / 2.0
            return s[n // 2]
        return sum(values) / len(values)

    line = []
    for yi in range(y_cells):
        row = [cell_height(grid[xi][yi]) for xi in range(x_cells) if len(grid[xi][yi]) >= p['min_points_per_cell']]
        if not row:
            continue
        row.sort()
        ti = min(int(len(row) * p['height_threshold_percentile']), len(row) - 1)
        threshold = row[ti]
        sx = sw = sz = 0.0
        for xi in range(x_cells):
            if len(grid[xi][yi]) < p['min_points_per_cell']:
                continue
            h = cell_height(grid[xi][yi])
            if h > threshold:
                w = h - threshold
                xc = p['x_min'] + xi * p['x_grid_resolution'] + p['x_grid_resolution'] / 2.0
                sx += xc * w
                sz += h * w
                sw += w
        if sw > 0:
            line.append([sx / sw, p['y_min'] + yi * p['y_grid_resolution'] + p['y_grid_resolution'] / 2.0, sz / sw])

    if len(line) >= 3:
        window = max(1, p['smoothing_window'])
        if window % 2 == 0:
            window += 1
        half = window // 2
        raw = [pt[0] for pt in line]
        for i in range(len(line)):
            lo, hi = max(0, i - half), min(len(line) - 1, i + half)
            line[i][0] = sum(raw[lo:hi + 1]) / (hi - lo + 1)

    ridge = []
    radius = min(p['x_grid_resolution'], p['y_grid_resolution']) * 0.7
    for cx, cy, _ in line:
        xi = int((cx - p['x_min']) / p['x_grid_resolution'])
        yi = int((cy - p['y_min']) / p['y_grid_resolution'])
        if xi < 0 or xi >= x_cells or yi < 0 or yi >= y_cells:
            continue
        values = sorted(grid[xi][yi], reverse=True)
        if not values:
            continue
        k = min(max(1, int(len(values) * p['ridge_keep_percent'] / 100.0)), len(values))
        z_min = values[k - 1]
        for px, py, pz in points_target.tolist():
            if math.sqrt((px - cx) ** 2 + (py - cy) ** 2) <= radius and pz >= z_min:
                ridge.append((px, py, pz))
    return [tuple(pt) for pt in line], ridge
