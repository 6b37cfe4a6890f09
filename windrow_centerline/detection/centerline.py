"""The centerline one cloud gives: a point per forward row that has a windrow, with what the
detector read in that row."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from windrow_centerline.choices import ForwardAxis


@dataclass(frozen=True, kw_only=True)
class Centerline:
    """One centerline point per forward row that has a windrow, near to far."""

    rows: np.ndarray  # row index in the grid
    forward: np.ndarray  # where the centre is read [m]: the row's middle, or (row_centroid points) its points' mean
    lateral: np.ndarray  # fitted (smoothed) lateral position [m]
    height: np.ndarray  # weighted mean cell height [m]
    lateral_raw: np.ndarray  # per-row weighted centroid before smoothing
    forward_axis: str = 'y'
    forward_raw: np.ndarray | None = None  # where in the row the centroid's points lie (mean forward)
    point_count: np.ndarray | None = None  # how many points the ridge's cells above the threshold hold
    crest: np.ndarray | None = None  # highest cell of the ridge above the row's ground line [m]; None: no ground line
    ridge_count: np.ndarray | None = None  # how many ridges the row holds (more than one: a neighbour)
    neighbour: np.ndarray | None = None  # lateral centroid of the nearest other ridge; NaN: none
    shadowed: np.ndarray | None = None  # the row lies in the shadow of a nearer part (see detector.shadowed_rows)
    sigma: np.ndarray | None = None  # lateral standard deviation of each row centroid [m] (noise.row_sigmas)
    # (K, 2): lateral centroid of the next ridge below and above this one on the lateral axis; NaN: none
    neighbours: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.rows.size)

    def xyz(self) -> np.ndarray:
        """(K, 3) float64 points in the target frame."""
        out = np.empty((len(self), 3))
        lateral_index, forward_index = (0, 1) if self.forward_axis == ForwardAxis.Y else (1, 0)
        out[:, lateral_index] = self.lateral
        out[:, forward_index] = self.forward
        out[:, 2] = self.height
        return out

    def take(self, keep: np.ndarray) -> Centerline:
        """The rows where ``keep`` (a bool per row) holds."""
        arrays = ('rows', 'forward', 'lateral', 'height', 'lateral_raw', 'forward_raw', 'point_count', 'crest',
                  'ridge_count', 'neighbour', 'shadowed', 'sigma', 'neighbours')
        return replace(self, **{name: getattr(self, name)[keep] for name in arrays if getattr(self, name) is not None})

    @classmethod
    def empty(cls, forward_axis: str = 'y') -> Centerline:
        nothing = np.empty(0)
        no_rows = np.empty(0, dtype=np.int64)
        return cls(rows=no_rows, forward=nothing, lateral=nothing, height=nothing, lateral_raw=nothing,
                   forward_axis=forward_axis, forward_raw=nothing, point_count=nothing, crest=nothing,
                   ridge_count=no_rows, neighbour=nothing, shadowed=np.empty(0, dtype=bool), sigma=nothing,
                   neighbours=np.empty((0, 2)))
