"""A drive's windrow mapped from the vehicle's pose, and how well the frames agree on it: accuracy
on any recorded drive, without ground truth.

Each frame's centerline (base_link) is placed in the pose's local frame. The same stretch of
windrow is seen from 10 m ahead down to 4 m ahead, so where the frames' lines fall there is the
windrow: the map is the median of every row placed, per bin along the drive. Each row's lateral
distance to the map, per sensor and range band, is the consistency figure. Positions along the
drive and across it are a station and an offset on the vehicle's path, smoothed over 2 m (any
smooth reference curve would do; this one follows the windrow where the tractor does).

The bins follow the data: a map point is the median of enough rows for its scatter (MapBinning),
so a drive recorded at a low rate, fast, or with long grid rows gets longer bins, and a stretch
too thin for them is a gap in the map, not the end of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Iterable

import numpy as np

from windrow_centerline.choices import ForwardAxis
from windrow_centerline.evaluation.metrics import DISTANCE_BANDS
from windrow_centerline.poses import PoseTrack, to_world

REFERENCE_SPACING = 0.1  # [m] between the reference curve's vertices
REFERENCE_SMOOTHING = 2.0  # [m] of path averaged into each vertex
REFERENCE_EXTENSION = 12.0  # [m] the reference goes on beyond the path's ends (rows are seen up to 10 m ahead)
MAP_BIN = 0.25  # [m] along the drive per map point, at the least
MAP_MAX_BIN = 2.0  # [m] at the most: longer, a bend's offset would change within one point
# A map point is the median of enough rows to be known within this (1 sigma) [m] ...
MAP_POINT_SIGMA = 0.0075
# ... and of at least this many: a median of two is their mean, one outlier moves it.
MAP_MIN_ROWS = 3
MAP_MAX_GAP = 1.0  # [m] between map points the map is interpolated over (at least two bins)
# The rows' scatter is taken about their median over stretches of this many rows, 1-5 m long.
SCATTER_ROWS, SCATTER_BIN, SCATTER_MAX_BIN = 10, 1.0, 5.0
BIN_STEP, BIN_FULL_SHARE = 0.05, 0.9  # the bins tried [m], and the share of them to be full
SEARCH = 3.0  # [m] around a row's expected station that its projection is looked for in
MAX_POSE_GAP = 0.5  # [s] default: a frame whose stamp falls in a longer gap of the pose is skipped


@dataclass(frozen=True)
class StampedLine:
    """One frame's centerline: (K, 3) points in base_link, near to far."""

    sensor: str
    stamp: float
    line: np.ndarray


@dataclass(kw_only=True)
class PlacedRows:
    """Every row placed, as columns: which sensor, its frame's stamp, how far ahead it was, where it lies."""

    sensors: list[str]
    sensor: np.ndarray  # (M,) index into sensors
    stamp: np.ndarray
    forward: np.ndarray  # [m] ahead of base_link when seen
    world: np.ndarray  # (M, 3) in the track's frame
    frames: dict[str, int] = field(default_factory=dict)  # frames placed, per sensor
    skipped: dict[str, int] = field(default_factory=dict)  # frames not placed, by why


def place_frames(track: PoseTrack, frames: Iterable[StampedLine], forward_axis: str = 'y',
                 max_gap: float = MAX_POSE_GAP) -> PlacedRows:
    """Each frame's rows in the track's frame at the pose of its stamp; frames outside the track or
    in a gap of it longer than ``max_gap`` are skipped and counted. Streams: only rows are kept."""
    forward_index = 1 if forward_axis == ForwardAxis.Y else 0
    sensors: list[str] = []
    parts: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    placed: dict[str, int] = {}
    skipped: dict[str, int] = {}
    for frame in frames:
        line = np.asarray(frame.line, dtype=np.float64).reshape(-1, 3)
        if line.shape[0] == 0:
            skipped['no line'] = skipped.get('no line', 0) + 1
            continue
        position, yaw, known = track.at(np.array([frame.stamp]), max_gap)
        if not known[0]:
            why = ('outside the pose' if frame.stamp < track.times[0] or frame.stamp > track.times[-1]
                   else f'in a pose gap over {max_gap:g} s')
            skipped[why] = skipped.get(why, 0) + 1
            continue
        if frame.sensor not in sensors:
            sensors.append(frame.sensor)
        placed[frame.sensor] = placed.get(frame.sensor, 0) + 1
        parts.append((np.full(line.shape[0], sensors.index(frame.sensor), dtype=np.int16),
                      np.full(line.shape[0], frame.stamp), line[:, forward_index], to_world(line, position[0], float(yaw[0]))))
    if not parts:
        return PlacedRows(sensors=sensors, sensor=np.empty(0, np.int16), stamp=np.empty(0), forward=np.empty(0),
                          world=np.empty((0, 3)), frames=placed, skipped=skipped)
    sensor, stamp, forward, world = (np.concatenate(column) for column in zip(*parts))
    return PlacedRows(sensors=sensors, sensor=sensor, stamp=stamp, forward=forward, world=world, frames=placed, skipped=skipped)


@dataclass(frozen=True)
class Reference:
    """A smooth curve along the vehicle's path: vertices REFERENCE_SPACING apart, unit tangents;
    vertex 0 at station ``origin`` (the path runs from station 0; the curve goes on straight
    REFERENCE_EXTENSION beyond either end, for the rows seen ahead of the last pose)."""

    xy: np.ndarray  # (V, 2)
    tangent: np.ndarray  # (V, 2)
    origin: float = 0.0

    @property
    def end(self) -> float:
        return self.origin + (self.xy.shape[0] - 1) * REFERENCE_SPACING

    def _vertex(self, station: np.ndarray) -> np.ndarray:
        return np.clip(np.rint((station - self.origin) / REFERENCE_SPACING).astype(np.int64), 0, self.xy.shape[0] - 1)

    def point(self, station: np.ndarray, offset: np.ndarray) -> np.ndarray:
        """(M, 2) at ``station`` along the curve and ``offset`` to its left."""
        index = self._vertex(station)
        along = station - (self.origin + index * REFERENCE_SPACING)
        t = self.tangent[index]
        normal = np.column_stack([-t[:, 1], t[:, 0]])
        return self.xy[index] + along[:, None] * t + offset[:, None] * normal

    def project(self, xy: np.ndarray, guess: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(station, offset to the left) of points, each searched within SEARCH of its ``guess``."""
        window = int(round(SEARCH / REFERENCE_SPACING))
        steps = np.arange(-window, window + 1)
        station, offset = np.empty(xy.shape[0]), np.empty(xy.shape[0])
        last = self.xy.shape[0] - 1
        for start in range(0, xy.shape[0], 20_000):  # bounded memory on long drives
            chunk = slice(start, start + 20_000)
            candidates = np.clip(self._vertex(guess[chunk])[:, None] + steps, 0, last)
            distance = np.sum((self.xy[candidates] - xy[chunk, None, :]) ** 2, axis=2)
            nearest = candidates[np.arange(candidates.shape[0]), np.argmin(distance, axis=1)]
            v, t = xy[chunk] - self.xy[nearest], self.tangent[nearest]
            station[chunk] = self.origin + nearest * REFERENCE_SPACING + np.sum(v * t, axis=1)
            offset[chunk] = t[:, 0] * v[:, 1] - t[:, 1] * v[:, 0]
        return station, offset


def travelled(track: PoseTrack) -> np.ndarray:
    """The distance along the track at each of its poses [m]."""
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(track.position[:, :2], axis=0).T))])


def reference_of(track: PoseTrack) -> Reference:
    """The track's path resampled every REFERENCE_SPACING, averaged over REFERENCE_SMOOTHING and
    carried on straight REFERENCE_EXTENSION beyond either end."""
    distance = travelled(track)
    stations = np.arange(0.0, distance[-1] + 1e-9, REFERENCE_SPACING)
    xy = np.column_stack([np.interp(stations, distance, track.position[:, axis]) for axis in (0, 1)])
    half = max(1, int(round(REFERENCE_SMOOTHING / REFERENCE_SPACING / 2)))
    kernel = np.ones(2 * half + 1)
    padded = np.pad(xy, ((half, half), (0, 0)), mode='reflect', reflect_type='odd')
    smooth = np.column_stack([np.convolve(padded[:, axis], kernel, mode='valid') / kernel.size for axis in (0, 1)])
    step = np.gradient(smooth, axis=0) if smooth.shape[0] > 1 else np.array([[1.0, 0.0]])
    tangent = step / np.maximum(np.linalg.norm(step, axis=1, keepdims=True), 1e-12)
    steps = np.arange(1, int(round(REFERENCE_EXTENSION / REFERENCE_SPACING)) + 1)[:, None] * REFERENCE_SPACING
    before = smooth[0] - steps[::-1] * tangent[0]
    after = smooth[-1] + steps * tangent[-1]
    return Reference(np.vstack([before, smooth, after]),
                     np.vstack([np.repeat(tangent[:1], len(steps), 0), tangent, np.repeat(tangent[-1:], len(steps), 0)]),
                     -float(steps[-1, 0]))


@dataclass(frozen=True)
class MapBinning:
    """How the rows are binned into map points: ``bin_m`` along the drive, each point the median of
    ``min_rows`` or more, from the rows' own ``rows_per_m`` along the drive and ``scatter_m``."""

    bin_m: float
    min_rows: int
    rows_per_m: float
    scatter_m: float

    @property
    def max_gap_m(self) -> float:
        """Map points this far apart or nearer are interpolated between."""
        return max(MAP_MAX_GAP, 2.0 * self.bin_m)

    @property
    def needed_bin_m(self) -> float:
        """The bin in which the rows, as dense as they are, give ``min_rows`` [m]."""
        return self.min_rows / self.rows_per_m if self.rows_per_m > 0 else math.inf

    def too_thin(self, frames: int) -> str:
        """Why no map point has rows enough, with what to change."""
        if self.rows_per_m <= 0:
            return f'{frames} frames placed, no row on the reference'
        scatter = (f'scattered {self.scatter_m * 100:.1f} cm' if math.isfinite(self.scatter_m)
                   else 'too few together to tell their scatter')
        return (f'{frames} frames placed, their rows {1.0 / self.rows_per_m:.2f} m apart along the drive '
                f'({scatter}); a map point needs {self.min_rows} rows within {self.bin_m:.2f} m: record at a '
                f'higher rate or with shorter grid rows, or map with --bin {math.ceil(self.needed_bin_m * 10) / 10:.1f}')


def binning_of(projected: Projected, bin_m: float | None = None) -> MapBinning:
    """The bins for these rows: the rows needed for MAP_POINT_SIGMA at their scatter (a median's
    standard error is 1.25 sigma / sqrt(n)), in the shortest bin that holds that many along the
    drive (``bin_m``: given)."""
    station = projected.station
    if station.size < 2:
        return MapBinning(bin_m or MAP_BIN, MAP_MIN_ROWS, 0.0, math.nan)
    low, high = np.percentile(station, [5.0, 95.0])
    rows_per_m = float(np.count_nonzero((station >= low) & (station <= high)) / max(float(high - low), 1e-6))
    # the scatter about the rows' median over stretches of about SCATTER_ROWS rows (at least 1 m)
    stretch = min(max(SCATTER_BIN, SCATTER_ROWS / rows_per_m), SCATTER_MAX_BIN)
    coarse = ((station - station.min()) / stretch).astype(np.int64)
    medians, counts = _bin_medians(coarse, projected.offset, int(coarse.max()) + 1)
    deviation = np.abs(projected.offset - medians[coarse])[counts[coarse] >= 3]
    scatter = 1.4826 * float(np.median(deviation)) if deviation.size else math.nan  # the MAD's sigma
    needed = (1.2533 * scatter / MAP_POINT_SIGMA) ** 2 if math.isfinite(scatter) else MAP_MIN_ROWS
    min_rows = max(MAP_MIN_ROWS, int(math.ceil(needed)))
    if bin_m is None:
        bin_m = _shortest_full_bin(station, min_rows, float(np.ptp(projected.rows.forward[projected.keep])))
    return MapBinning(float(bin_m), min_rows, rows_per_m, scatter)


def _shortest_full_bin(station: np.ndarray, min_rows: int, seen_over: float) -> float:
    """The shortest bin (MAP_BIN .. MAP_MAX_BIN, in steps of BIN_STEP) in which BIN_FULL_SHARE of
    the bins hold ``min_rows``, along the stretch every row of the grid (``seen_over`` [m] of it)
    has seen: the rows of frames a fixed distance apart fall unevenly into bins, so the mean alone
    would leave many short; the drive's first and last metres are seen by fewer rows."""
    low, high = float(station.min()) + seen_over, float(station.max()) - seen_over
    if high - low < 4 * MAP_MAX_BIN:  # a short drive: its middle
        low, high = np.percentile(station, [25.0, 75.0])
    middle = station[(station >= low) & (station <= high)] - low
    # a stretch of MAP_MAX_BIN without rows enough even for one point (a gap) is the map's gap, not thin binning
    seen = np.bincount((middle / MAP_MAX_BIN).astype(np.int64)) >= min_rows
    for bin_m in np.arange(MAP_BIN, MAP_MAX_BIN + 1e-9, BIN_STEP):
        counts = np.bincount((middle / bin_m).astype(np.int64))[:-1]  # the last, cut short by the stretch
        counted = counts[seen[(np.arange(counts.size) * bin_m / MAP_MAX_BIN).astype(np.int64)]]
        if counted.size and np.mean(counted >= min_rows) >= BIN_FULL_SHARE:
            return float(round(bin_m, 6))
    return MAP_MAX_BIN


@dataclass(frozen=True)
class WindrowMap:
    """The consensus line: offsets from the reference at stations ``binning.bin_m`` apart (NaN: too
    few rows)."""

    reference: Reference
    station: np.ndarray
    offset: np.ndarray
    up: np.ndarray  # the median height of the rows there
    rows: np.ndarray  # how many rows each point is the median of
    binning: MapBinning

    def offset_at(self, station: np.ndarray) -> np.ndarray:
        """The map's offset at ``station``, linear between its points; NaN beyond it and over gaps
        longer than the binning's max_gap_m."""
        valid = np.isfinite(self.offset)
        s, d = self.station[valid], self.offset[valid]
        out = np.full(np.shape(station), np.nan)
        if s.size < 2:
            return out
        after = np.clip(np.searchsorted(s, station), 1, s.size - 1)
        inside = (station >= s[0]) & (station <= s[-1]) & (s[after] - s[after - 1] <= self.binning.max_gap_m + 1e-9)
        out[inside] = np.interp(station[inside], s, d)
        return out

    def world(self) -> np.ndarray:
        """(P, 3) the map's points in the track's frame (where known)."""
        valid = np.isfinite(self.offset)
        return np.column_stack([self.reference.point(self.station[valid], self.offset[valid]), self.up[valid]])


def _bin_medians(bins: np.ndarray, values: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The median of ``values`` per bin 0..count-1 (NaN for an empty bin), and the counts."""
    order = np.lexsort((values, bins))
    sorted_values, sorted_bins = values[order], bins[order]
    counts = np.bincount(sorted_bins, minlength=count)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    medians = np.full(count, np.nan)
    filled = counts > 0
    low = starts[filled] + (counts[filled] - 1) // 2
    high = starts[filled] + counts[filled] // 2
    medians[filled] = 0.5 * (sorted_values[low] + sorted_values[high])
    return medians, counts


@dataclass(frozen=True)
class Projected:
    """The placed rows as station and offset on the reference (beyond its ends: dropped)."""

    rows: PlacedRows
    keep: np.ndarray  # (M,) bool: on the reference
    station: np.ndarray  # of the kept rows
    offset: np.ndarray


def project_rows(track: PoseTrack, reference: Reference, rows: PlacedRows) -> Projected:
    """Each row's station and offset; its projection is looked for around its frame's station plus
    how far ahead it was."""
    distance = travelled(track)
    guess = np.interp(rows.stamp, track.times, distance) + rows.forward
    station, offset = reference.project(rows.world[:, :2], guess)
    keep = (station >= reference.origin) & (station <= reference.end)
    return Projected(rows, keep, station[keep], offset[keep])


def consensus(projected: Projected, reference: Reference, bin_m: float | None = None) -> WindrowMap:
    """The map: per bin along the drive (binning_of), the median offset of every row there, where
    there are rows enough."""
    binning = binning_of(projected, bin_m)
    count = int(np.ceil((reference.end - reference.origin) / binning.bin_m)) + 1
    bins = np.clip(((projected.station - reference.origin) / binning.bin_m).astype(np.int64), 0, count - 1)
    offset, counts = _bin_medians(bins, projected.offset, count)
    up, _ = _bin_medians(bins, projected.rows.world[projected.keep, 2], count)
    offset[counts < binning.min_rows] = np.nan
    return WindrowMap(reference, reference.origin + (np.arange(count) + 0.5) * binning.bin_m, offset, up, counts,
                      binning)


def _figures(residuals: np.ndarray) -> dict[str, float | int]:
    finite = residuals[np.isfinite(residuals)]
    if finite.size == 0:
        return {'rmse_m': float('nan'), 'p95_m': float('nan'), 'max_m': float('nan'), 'rows': 0}
    size = np.abs(finite)
    return {'rmse_m': float(np.sqrt(np.mean(finite ** 2))), 'p95_m': float(np.percentile(size, 95)),
            'max_m': float(size.max()), 'rows': int(finite.size)}


def consistency(projected: Projected, windrow: WindrowMap, bands: tuple[tuple[float, float], ...] = DISTANCE_BANDS
                ) -> dict[str, dict[str, dict[str, float | int]]]:
    """Per sensor and range band ('4-6 m', ...; 'all'): each row's lateral distance to the map."""
    residual = projected.offset - windrow.offset_at(projected.station)
    rows = projected.rows
    sensor, forward = rows.sensor[projected.keep], rows.forward[projected.keep]
    out: dict[str, dict[str, dict[str, float | int]]] = {}
    for index, name in enumerate(rows.sensors):
        mine = sensor == index
        out[name] = {f'{low:g}-{high:g} m': _figures(residual[mine & (forward >= low) & (forward < high)])
                     for low, high in bands}
        out[name]['all'] = _figures(residual[mine])
    return out


def on_reference(track: PoseTrack, reference: Reference) -> tuple[np.ndarray, np.ndarray]:
    """(station, offset to the left) of the vehicle at each pose, on the reference."""
    return reference.project(track.position[:, :2], travelled(track))


def vehicle_offset(track: PoseTrack, windrow: WindrowMap) -> np.ndarray:
    """The vehicle's lateral offset from the map at each pose (positive: to its left; NaN where
    the map is not known)."""
    station, offset = on_reference(track, windrow.reference)
    return offset - windrow.offset_at(station)


@dataclass(frozen=True)
class DriveMap:
    """A drive mapped: the map, every row's projection, and the figures."""

    windrow: WindrowMap
    projected: Projected
    consistency: dict
    vehicle: dict


def map_drive(track: PoseTrack, frames: Iterable[StampedLine], forward_axis: str = 'y',
              max_gap: float = MAX_POSE_GAP, bin_m: float | None = None) -> DriveMap:
    """The map and its figures for ``frames`` seen from ``track`` (``bin_m``: else from the rows)."""
    rows = place_frames(track, frames, forward_axis, max_gap)
    reference = reference_of(track)
    projected = project_rows(track, reference, rows)
    windrow = consensus(projected, reference, bin_m)
    driven = _figures(vehicle_offset(track, windrow))
    driven['poses'] = driven.pop('rows')
    return DriveMap(windrow, projected, consistency(projected, windrow), driven)


def map_error(windrow: WindrowMap, truth_track: PoseTrack, truth: Iterable[StampedLine], max_gap: float = MAX_POSE_GAP,
              forward_axis: str = 'y') -> dict[str, float | int]:
    """The map against the true centreline: the truth's lines placed with the true pose, each
    point's offset against the map's at its station (a simulated drive)."""
    projected = project_rows(truth_track, windrow.reference, place_frames(truth_track, truth, forward_axis, max_gap))
    return _figures(windrow.offset_at(projected.station) - projected.offset)
