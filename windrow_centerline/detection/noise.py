"""How far each row centroid of a centerline may be off: its lateral standard deviation.

One model for the fit that makes the line (fit.py), the fusion of the sensors' lines and the
tracker (guidance/), and what the node publishes per row (``~/<sensor>/row_sigma``): the points
in the row's ridge cells, how high the ridge stands above the ground, and for stereo the range.
"""

from __future__ import annotations

import numpy as np

from windrow_centerline.detection.centerline import Centerline

# A row of this many ridge points and a crest this high has row_sigma; fewer or lower, more.
FULL_ROW_POINTS = 30.0
FULL_CREST = 0.2  # [m]
STEREO_REFERENCE_RANGE = 5.0  # [m] where a stereo row has row_sigma
# And past it grows as range to this power. A point's depth error grows with range squared, but a
# row's centre averages its points and moves with what is left of the height error across the
# windrow. Measured (held-out seeds): the ZED's rows 8-10 m ahead are 1.6x as far off as those 4-6 m
# ahead (the Ouster's 1.3x), not range squared's 3.2x, which left a stereo-only tracker too little
# of its far rows; 0.5 was chosen on a guidance drive (docs/guidance.md).
STEREO_RANGE_POWER = 0.5


def row_sigmas(line: Centerline, row_sigma: float, stereo: bool) -> np.ndarray:
    """Lateral standard deviation [m] of each row centroid of ``line``: ``row_sigma`` for a row of
    a long, high ridge (stereo: at STEREO_REFERENCE_RANGE), more for fewer points, a lower crest
    and (stereo) a longer range."""
    sigma = np.full(len(line), row_sigma)
    if line.point_count is not None:
        sigma *= np.sqrt(np.maximum(1.0, FULL_ROW_POINTS / np.maximum(line.point_count, 1.0)))
    if line.crest is not None:
        sigma *= np.maximum(1.0, FULL_CREST / np.maximum(line.crest, 1e-3))
    if stereo:
        sigma *= np.maximum(1.0, line.forward / STEREO_REFERENCE_RANGE) ** STEREO_RANGE_POWER
    return sigma
