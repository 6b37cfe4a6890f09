"""Read once, score many: every setting of a sweep on each cloud as it is read, over one time
chunk of a bag; per-frame figures kept, not the clouds or the lines.

A chunk reads a little before and after the recording times it owns: before, the latest cloud
of each sensor, so a stereo cloud near its start is lent the LiDAR ground it would be lent in one
pass over the whole bag (only those are detected); after, so an Ouster frame near its end finds
the ZED frame nearest it. It keeps only the frames (and the pairs of Ouster frames) it owns, so
chunks put together give what one pass gives.
No scheduler here: see cli/cluster.py for running chunks in parallel.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import functools
import math
from pathlib import Path
import resource
from typing import Any, Sequence

from windrow_centerline.detection.lending import LEND_MAX_AGE, GroundLender
from windrow_centerline.evaluation.bags import (
    PAIR_MAX_DIFF,
    FrameFigures,
    FrameLine,
    PairScore,
    frame_figures,
    pair_figures,
    summaries,
)
from windrow_centerline.io.bagread import BagCloud, BagClouds, bag_extent
from windrow_centerline.settings import DetectorSettings

# Read before a chunk's start [s]: the LiDAR cloud a stereo cloud near it is lent (LEND_MAX_AGE by
# stamp), with room for a sensor's stamps trailing its recording time.
READ_BEFORE = LEND_MAX_AGE + 0.85
READ_AFTER = PAIR_MAX_DIFF  # the ZED frame nearest an Ouster frame is at most this far
CHUNK_SECONDS = 10.0
MIN_AUTO_CHUNK = 1.0  # [s]: shorter, the reading before each chunk weighs more than its clouds


@dataclass(frozen=True)
class Chunk:
    """The clouds of ``bag`` recorded from ``start_ns`` to before ``stop_ns``."""

    bag: str
    start_ns: int
    stop_ns: int
    clouds: int  # about how many (from the bag's index, spread evenly over its time): for progress


@dataclass
class ChunkResult:
    """Per setting, the frames and the scored pairs the chunk owns (and their lines if asked)."""

    chunk: Chunk
    clouds: int  # clouds it owns, read
    frames: list[list[FrameFigures]]
    pairs: list[list[PairScore]]
    lines: list[list[FrameLine]] | None = None
    peak_memory_mb: float = 0.0  # of the process that ran it, so far


def plan_chunks(bag: str | Path, seconds: float | None = CHUNK_SECONDS, workers: int = 1) -> list[Chunk]:
    """The bag in chunks of ``seconds`` of recording time (0 or less: one chunk; None: CHUNK_SECONDS,
    shorter for a bag too short to give each of ``workers`` two chunks, down to MIN_AUTO_CHUNK)."""
    extent = bag_extent(bag)
    span = max(extent.end_ns - extent.start_ns, 1)
    if seconds is None:
        seconds = min(CHUNK_SECONDS, max(MIN_AUTO_CHUNK, span * 1e-9 / (2 * workers)))
    count = 1 if seconds <= 0 else max(1, math.ceil(span / (seconds * 1e9)))
    edges = [extent.start_ns + (span * k) // count for k in range(count + 1)]
    return [Chunk(str(bag), edges[k], edges[k + 1], round(extent.clouds * (k + 1) / count) - round(extent.clouds * k / count))
            for k in range(count)]


def evaluate_chunk(chunk: Chunk, combos: Sequence[dict[str, Any]], urdf: str | None = None, score: str = 'paper',
                   keep_lines: bool = False) -> ChunkResult:
    """Every cloud of the chunk (and its margins) through the detector once per setting in
    ``combos``; settings with the same grid share it."""
    settings = [DetectorSettings.from_values(values) for values in combos]
    lenders = [GroundLender() for _ in settings]  # one per setting: each lends its own ground
    lines: list[list[FrameLine]] = [[] for _ in settings]
    owned: list[bool] = []  # per cloud detected: whether its recording time is the chunk's
    before: dict[str, BagCloud] = {}  # the latest cloud of each sensor before the chunk

    def run(cloud: BagCloud) -> None:
        grids: dict = {}
        for index, setting in enumerate(settings):
            line = lenders[index].detect(cloud.points, cloud.mount, setting, cloud.sensor, cloud.stamp,
                                         with_ridge=False, grids=grids, alpha=cloud.alpha).centerline
            lines[index].append(FrameLine(sensor=cloud.sensor, stamp=cloud.stamp, recorded_s=cloud.recorded_ns * 1e-9,
                                          line=line.xyz(), rows=line.rows,
                                          truth=cloud.truth, shadowed=line.shadowed, crest=line.crest))
        owned.append(chunk.start_ns <= cloud.recorded_ns < chunk.stop_ns)  # in ns: seconds as floats round

    clouds = BagClouds(chunk.bag, urdf, start_ns=max(0, chunk.start_ns - int(READ_BEFORE * 1e9)),
                       stop_ns=chunk.stop_ns + int(READ_AFTER * 1e9))
    for cloud in clouds:
        if cloud.recorded_ns < chunk.start_ns:
            before[cloud.sensor] = cloud
            continue
        for earlier in sorted(before.values(), key=lambda c: c.recorded_ns):  # what the lenders hold at the start
            run(earlier)
        before.clear()
        run(cloud)
    frames, pairs, kept = [], [], []
    for setting_lines in lines:
        mine = [f for f, is_mine in zip(setting_lines, owned) if is_mine]
        ids = {id(f) for f in mine}
        frames.append([frame_figures(f) for f in mine])
        pairs.append(pair_figures(setting_lines, score, functools.partial(_is_among, ids)))
        kept.append(mine)
    return ChunkResult(chunk, sum(owned), frames, pairs, kept if keep_lines else None, peak_memory_mb())


def _is_among(ids: set[int], frame: Any) -> bool:
    """Whether ``frame`` is one of the frames whose ids are ``ids`` (the chunk's own)."""
    return id(frame) in ids


def peak_memory_mb() -> float:
    """The largest resident memory this process has had [MB] (Linux reports it in kB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


@dataclass
class BagResults:
    """One bag's chunk results put together, in recording order."""

    bag: str
    frames: list[list[FrameFigures]] = field(default_factory=list)
    pairs: list[list[PairScore]] = field(default_factory=list)
    lines: list[list[FrameLine]] | None = None


def combine(results: Sequence[ChunkResult], n_settings: int) -> dict[str, BagResults]:
    """Chunk results by bag, each bag's chunks in time order (they own disjoint times)."""
    out: dict[str, BagResults] = {}
    for result in sorted(results, key=lambda r: (r.chunk.bag, r.chunk.start_ns)):
        bag = out.setdefault(result.chunk.bag, BagResults(result.chunk.bag, [[] for _ in range(n_settings)],
                                                           [[] for _ in range(n_settings)]))
        for index in range(n_settings):
            bag.frames[index].extend(result.frames[index])
            bag.pairs[index].extend(result.pairs[index])
        if result.lines is not None:
            if bag.lines is None:
                bag.lines = [[] for _ in range(n_settings)]
            for index in range(n_settings):
                bag.lines[index].extend(result.lines[index])
    return out


def bag_summaries(bag: BagResults, combos: Sequence[dict[str, Any]], score: str = 'paper') -> list[dict]:
    """Per setting, the bag's result as windrow_centerline_eval reports it."""
    out = []
    for index, values in enumerate(combos):
        result = {'bag': bag.bag, 'values': values, **summaries(bag.frames[index], bag.pairs[index], score)}
        if bag.lines is not None:
            result['lines'] = bag.lines[index]
        out.append(result)
    return out
