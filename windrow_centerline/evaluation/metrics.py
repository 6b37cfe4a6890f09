"""Accuracy of centerlines against ground truth (numpy only)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from windrow_centerline.sim.truth import lateral_at

# The targets per scenario over 4-10 m ahead [m], a LiDAR's and a stereo camera's: RMSE and p99.
RMSE_TARGETS = {'lidar': 0.02, 'stereo': 0.03}
P99_TARGETS = {'lidar': 0.04, 'stereo': 0.05}
# And no centerline point further off than this [m] over BOUND_BAND [m ahead): where the
# look-ahead sits (the maximum over 4-10 m is reported, without a target).
MAX_ERROR_TARGET = 0.06
BOUND_BAND = (4.0, 8.0)
# The distance bands [m ahead) the summaries are also given per (the paper's 4-10 m in thirds).
DISTANCE_BANDS = ((4.0, 6.0), (6.0, 8.0), (8.0, 10.0))
MIN_SECTION_ROWS = 4  # rows with a crest a frame needs before its crest variation means anything
# How far an RMSE pooled over seeds could move with other seeds: its middle SEED_SPREAD_LEVEL over
# SEED_SPREAD_DRAWS draws of the seeds again with replacement (bootstrap), the same draws every run.
SEED_SPREAD_LEVEL = 0.9
SEED_SPREAD_DRAWS = 2000


def lateral_errors(line: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per centerline point (K, 3; x lateral, y forward): its lateral minus the truth's at the
    same forward distance; NaN where the truth has no windrow there."""
    line = np.asarray(line, dtype=np.float64).reshape(-1, 3)
    if line.shape[0] == 0:
        return np.empty(0)
    return line[:, 0] - lateral_at(np.asarray(truth, dtype=np.float64).reshape(-1, 3), line[:, 1])


def error_summary(per_frame: list[np.ndarray], frames: int, bound: float = MAX_ERROR_TARGET) -> dict[str, float]:
    """RMSE, p95, p99 and max of |error|, bias, over all points; how many points are more than
    ``bound`` off (a maximum grows with the sample, the share of points over a bound does not);
    share of frames with a line."""
    values = np.concatenate([e[np.isfinite(e)] for e in per_frame]) if per_frame else np.empty(0)
    with_line = sum(1 for e in per_frame if np.isfinite(e).any())
    if values.size == 0:
        nan = float('nan')
        return {'rmse': nan, 'p95': nan, 'p99': nan, 'max': nan, 'bias': nan, 'points': 0,
                'bound': bound, 'over_bound': 0, 'frames_with_line': with_line / frames if frames else nan}
    return {
        'rmse': float(np.sqrt(np.mean(values**2))),
        'p95': float(np.percentile(np.abs(values), 95)),
        'p99': float(np.percentile(np.abs(values), 99)),
        'max': float(np.max(np.abs(values))),
        'bias': float(np.mean(values)),
        'points': int(values.size),
        'bound': bound,
        'over_bound': int(np.count_nonzero(np.abs(values) > bound)),
        'frames_with_line': with_line / frames if frames else float('nan'),
    }


def target_verdict(per_scenario: dict[str, dict], stereo: bool) -> dict:
    """One sensor's FrameErrors.summary per scenario against its targets (stereo or LiDAR): the
    RMSE and p99 bounds, and no point over MAX_ERROR_TARGET within BOUND_BAND (a summary's
    'bound_band'; without one, all its points); the scenarios that meet each, those that miss
    with their figure (RMSE, p99 [m]; points over the bound), and each scenario's 'rmse_spread'
    if its summary has one (over the seeds drawn again). A scenario without points misses all."""
    kind = 'stereo' if stereo else 'lidar'
    seen = {n: f for n, f in per_scenario.items() if f['points']}
    over = {n: f.get('bound_band', f)['over_bound'] for n, f in per_scenario.items()}

    def missed(key: str, bound: float) -> dict[str, float]:
        return {n: f[key] for n, f in per_scenario.items() if n not in seen or f[key] > bound}

    rmse_missed, p99_missed = missed('rmse', RMSE_TARGETS[kind]), missed('p99', P99_TARGETS[kind])
    return {'rmse_bound': RMSE_TARGETS[kind], 'p99_bound': P99_TARGETS[kind], 'max_bound': MAX_ERROR_TARGET,
            'max_band': list(BOUND_BAND), 'scenarios': len(per_scenario),
            'rmse_met': [n for n in seen if n not in rmse_missed], 'p99_met': [n for n in seen if n not in p99_missed],
            'max_met': [n for n in seen if over[n] == 0],
            'rmse_missed': rmse_missed, 'p99_missed': p99_missed,
            'rmse_spread': {n: f['rmse_spread'] for n, f in per_scenario.items() if 'rmse_spread' in f},
            'max_missed': {n: over[n] for n in per_scenario if n not in seen or over[n] > 0}}


def banded_summaries(per_frame: list[np.ndarray], forward: list[np.ndarray], frames: int,
                     bands: tuple[tuple[float, float], ...] = DISTANCE_BANDS) -> dict[str, dict[str, float]]:
    """error_summary per distance band ('4-6 m': ...) of the points whose ``forward`` position
    (one array per frame, as ``per_frame``) lies in [low, high)."""
    return {f'{low:g}-{high:g} m': band_summary(per_frame, forward, frames, (low, high)) for low, high in bands}


def band_summary(per_frame: list[np.ndarray], forward: list[np.ndarray], frames: int,
                 band: tuple[float, float]) -> dict[str, float]:
    """error_summary of the points whose ``forward`` position lies in [low, high) of ``band``."""
    low, high = band
    return error_summary([e[(f >= low) & (f < high)] for e, f in zip(per_frame, forward)], frames)


def seed_squares(per_seed: list[list[np.ndarray]]) -> np.ndarray:
    """(seeds, 2): the sum of squares and the count of each seed's finite errors (its frames)."""
    out = np.zeros((len(per_seed), 2))
    for index, frames in enumerate(per_seed):
        for errors in frames:
            finite = errors[np.isfinite(errors)]
            out[index] += (float(np.sum(finite**2)), finite.size)
    return out


def _resampled_rmse(squares: np.ndarray, draws: np.ndarray) -> np.ndarray:
    """The pooled RMSE of each row of seed indices in ``draws``; NaN for a draw without points."""
    total = squares[draws].sum(axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.sqrt(total[:, 0] / total[:, 1])


def _seed_draws(n_seeds: int) -> np.ndarray:
    return np.random.default_rng(0).integers(0, n_seeds, (SEED_SPREAD_DRAWS, n_seeds))


def _middle(values: np.ndarray) -> list[float]:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return [float('nan'), float('nan')]
    tail = 50 * (1 - SEED_SPREAD_LEVEL)
    return [float(v) for v in np.percentile(values, [tail, 100 - tail])]


def rmse_spread(squares: np.ndarray) -> list[float]:
    """[low, high]: the middle SEED_SPREAD_LEVEL of the pooled RMSE over the seeds drawn again
    (``squares``: seed_squares); NaN with fewer than two seeds (nothing to draw from)."""
    if squares.shape[0] < 2:
        return [float('nan'), float('nan')]
    return _middle(_resampled_rmse(squares, _seed_draws(squares.shape[0])))


def rmse_difference(squares: np.ndarray, reference: np.ndarray) -> dict:
    """RMSE of ``squares`` minus that of ``reference`` (the same seeds, as seed_squares), and
    [low, high], the middle SEED_SPREAD_LEVEL of that difference with the same seeds drawn again
    for both (paired: what both share, the scenes, does not count as spread)."""
    every_seed = np.arange(squares.shape[0])[None, :]
    difference = float((_resampled_rmse(squares, every_seed) - _resampled_rmse(reference, every_seed))[0])
    if squares.shape[0] < 2:
        return {'difference': difference, 'spread': [float('nan'), float('nan')]}
    draws = _seed_draws(squares.shape[0])
    return {'difference': difference, 'spread': _middle(_resampled_rmse(squares, draws)
                                                        - _resampled_rmse(reference, draws))}


def crest_variation(forward: np.ndarray, crest: np.ndarray) -> float | None:
    """How much a windrow's crest height varies along one frame's rows: the RMS of the crests
    about a straight line over ``forward``, as a share of their mean; None under MIN_SECTION_ROWS.

    About a line, not the mean, because a sensor's crest can fall steadily with range (the
    ZED's smoothing reads the far crests low) without the windrow varying."""
    keep = np.isfinite(crest) & np.isfinite(forward)
    if np.count_nonzero(keep) < MIN_SECTION_ROWS:
        return None
    forward, crest = forward[keep], crest[keep]
    mean = float(crest.mean())
    if mean <= 0.0 or np.ptp(forward) <= 0.0:
        return None
    trend = np.polyval(np.polyfit(forward, crest, 1), forward)
    return float(np.sqrt(np.mean((crest - trend) ** 2)) / mean)


@dataclass
class FrameErrors:
    """One sensor's centerline errors per frame, how far ahead each point lies, and how much the
    windrow's crest varied along the frame's rows (crest_variation; NaN: too few rows)."""

    errors: list[np.ndarray] = field(default_factory=list)
    forward: list[np.ndarray] = field(default_factory=list)
    crest_variations: list[float] = field(default_factory=list)

    def add(self, line: np.ndarray, truth: np.ndarray, crest: np.ndarray | None = None) -> None:
        """Score one frame's centerline (K, 3; x lateral, y forward) against the truth; ``crest``
        (K,): each row's crest height, for how lumpy the windrow read."""
        line = np.asarray(line, dtype=np.float64).reshape(-1, 3)
        self.errors.append(lateral_errors(line, truth))
        self.forward.append(line[:, 1].copy())
        variation = None if crest is None else crest_variation(line[:, 1], np.asarray(crest, dtype=np.float64))
        self.crest_variations.append(float('nan') if variation is None else variation)

    def extend(self, other: FrameErrors) -> None:
        """Pool another run's frames after these (``other`` is left as it is)."""
        self.errors.extend(other.errors)
        self.forward.extend(other.forward)
        self.crest_variations.extend(other.crest_variations)

    def summary(self, frames: int) -> dict:
        """error_summary over all points of ``frames`` frames, with 'bands': the same per
        DISTANCE_BANDS, 'bound_band': over BOUND_BAND (the maximum's target), and 'crest_variation':
        the median over the frames that had one."""
        read = np.asarray(self.crest_variations, dtype=np.float64)
        read = read[np.isfinite(read)]
        return {**error_summary(self.errors, frames), 'bands': banded_summaries(self.errors, self.forward, frames),
                'bound_band': band_summary(self.errors, self.forward, frames, BOUND_BAND),
                'crest_variation': float(np.median(read)) if read.size else float('nan')}
