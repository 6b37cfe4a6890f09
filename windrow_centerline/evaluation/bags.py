"""Offline evaluation of bags: the detector on every cloud, sensors paired by recording time,
the paper's agreement score (and the reference analyzer's), and error against ground truth.

No DDS: bags are read with rosbags and the clouds parsed from their CDR bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from windrow_centerline import topics
from windrow_centerline.detection.agreement import PAIR_MAX_DIFF, paper_score
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.lending import GroundLender
from windrow_centerline.evaluation.metrics import (
    DISTANCE_BANDS,
    banded_summaries,
    crest_variation,
    error_summary,
    lateral_errors,
)
from windrow_centerline.io import bagwrite
from windrow_centerline.io import message_builders as messages
from windrow_centerline.io.bag_poses import POSE_TYPES, TF_TOPIC
from windrow_centerline.io.bagread import CLOUD_TYPE, BagClouds, open_reader, pair_by_time, raw_messages
from windrow_centerline.settings import DetectorSettings

SCORES = ('paper', 'analyzer')


@dataclass(frozen=True, kw_only=True)
class FrameLine:
    sensor: str
    stamp: float
    recorded_s: float
    line: np.ndarray  # (K, 3) in the target frame: x lateral, y forward
    rows: np.ndarray  # (K,) the grid row of each point: the sensors' points are paired by it
    truth: np.ndarray | None
    shadowed: np.ndarray | None = None  # (K,) bool: the row lay in the shadow of a nearer part (the fit gave it)
    crest: np.ndarray | None = None  # (K,) the ridge's highest cell above the row's ground line [m]

    def in_band(self, low: float, high: float) -> FrameLine:
        """The points from ``low`` to ``high`` [m] ahead."""
        keep = (self.line[:, 1] >= low) & (self.line[:, 1] < high)
        return replace(self, line=self.line[keep], rows=self.rows[keep],
                       shadowed=None if self.shadowed is None else self.shadowed[keep],
                       crest=None if self.crest is None else self.crest[keep])


def bag_lines(bag: Path, settings: DetectorSettings, urdf_path: Path | None = None,
              target_frame: str = 'base_link') -> list[FrameLine]:
    """Every cloud of the bag through the detector; sensors named as the node names them."""
    out = []
    lender = GroundLender()  # in recording order, as the node gets them
    for cloud in BagClouds(bag, urdf_path, target_frame):
        line = lender.detect(cloud.points, cloud.mount, settings, cloud.sensor, cloud.stamp, with_ridge=False,
                             alpha=cloud.alpha).centerline
        out.append(FrameLine(sensor=cloud.sensor, stamp=cloud.stamp, recorded_s=cloud.recorded_ns * 1e-9,
                             line=line.xyz(), rows=line.rows, truth=cloud.truth,
                             shadowed=line.shadowed, crest=line.crest))
    return out


def analyzer_score(zed: np.ndarray, ouster: np.ndarray) -> float | None:
    """The reference analyzer's score: 1 - mean distance (ground plane) from each ZED centerline
    point to the nearest Ouster point, floored at 0; None without points."""
    if len(zed) == 0 or len(ouster) == 0:
        return None
    distance = np.linalg.norm(zed[:, None, :2] - ouster[None, :, :2], axis=2).min(axis=1)
    return max(0.0, 1.0 - float(distance.mean()))


def paper_score_of(a: FrameLine, b: FrameLine) -> float | None:
    """The paper's score 1 - |mean lateral offset| over the grid rows both lines have."""
    return paper_score(_as_centerline(a), _as_centerline(b))


def _as_centerline(frame: FrameLine) -> Centerline:
    points = np.asarray(frame.line, dtype=np.float64).reshape(-1, 3)
    return Centerline(rows=np.asarray(frame.rows), forward=points[:, 1], lateral=points[:, 0], height=points[:, 2],
                      lateral_raw=points[:, 0])


def pairs(lines: list[FrameLine], first: str = 'ouster', second: str = 'zed') -> list[tuple[FrameLine, FrameLine]]:
    """Each ``first`` frame with the nearest ``second`` frame in recording time, within 50 ms."""
    a = [f for f in lines if f.sensor == first]
    b = [f for f in lines if f.sensor == second]
    return [(a[i], b[j]) for i, j in pair_by_time([f.recorded_s for f in a], [f.recorded_s for f in b], PAIR_MAX_DIFF)]


@dataclass(frozen=True, kw_only=True)
class FrameFigures:
    """What the summaries need of one frame's line: kept instead of the line and its truth, so a
    long bag's results stay small."""

    sensor: str
    stamp: float
    recorded_s: float
    rows: int  # centerline points
    rows_in_shadow: int | None  # None: the detector did not say
    lateral: np.ndarray  # (K,) the points' lateral positions
    forward: np.ndarray  # (K,)
    errors: np.ndarray | None  # (K,) against the truth (NaN where it has no windrow); None: no truth
    crest_height: float | None  # mean crest of a frame whose crest variation is known
    crest_variation: float | None


@dataclass(frozen=True)
class PairScore:
    """One Ouster frame and the ZED frame paired with it: the score, and the paper's per band."""

    recorded_s: float  # the Ouster frame's
    ouster_stamp: float
    zed_stamp: float
    score: float
    bands: tuple[float | None, ...]  # per DISTANCE_BANDS


def frame_figures(frame: FrameLine) -> FrameFigures:
    line = frame.line.reshape(-1, 3)
    variation = None if frame.crest is None else crest_variation(line[:, 1], frame.crest)
    return FrameFigures(sensor=frame.sensor, stamp=frame.stamp, recorded_s=frame.recorded_s, rows=len(line),
                        rows_in_shadow=None if frame.shadowed is None else int(np.count_nonzero(frame.shadowed)),
                        lateral=line[:, 0].copy(), forward=line[:, 1].copy(),
                        errors=None if frame.truth is None else lateral_errors(line, frame.truth),
                        crest_height=None if variation is None or frame.crest is None else float(np.nanmean(frame.crest)),
                        crest_variation=variation)


def pair_figures(lines: list[FrameLine], score: str = 'paper',
                 keep: Callable[[FrameLine], bool] | None = None) -> list[PairScore]:
    """The scored pairs of ``lines`` (pairs without a score are left out; with ``keep``, only the
    pairs of the Ouster frames it keeps)."""
    out = []
    for ouster, zed in pairs(lines):
        if keep is not None and not keep(ouster):
            continue
        value = paper_score_of(ouster, zed) if score == 'paper' else analyzer_score(zed.line, ouster.line)
        if value is not None:
            bands = tuple(paper_score_of(ouster.in_band(low, high), zed.in_band(low, high)) for low, high in DISTANCE_BANDS)
            out.append(PairScore(ouster.recorded_s, ouster.stamp, zed.stamp, value, bands))
    return out


def _stats(values: list[float]) -> dict[str, float]:
    array = np.asarray(values, dtype=np.float64)
    if array.size == 0:
        return {k: float('nan') for k in ('mean', 'std', 'median', 'min', 'max')}
    return {'mean': float(array.mean()), 'std': float(array.std()), 'median': float(np.median(array)),
            'min': float(array.min()), 'max': float(array.max())}


def agreement_of(frames: list[FrameFigures], scored: list[PairScore], score: str = 'paper',
                 extremes: int = 3) -> dict:
    """The paper's Section 4.2 summary over the scored pairs."""
    ranked = sorted(scored, key=lambda pair: pair.score)
    start = min((f.recorded_s for f in frames), default=0.0)
    describe = lambda pair: {'score': pair.score, 'time': pair.recorded_s - start, 'recorded': pair.recorded_s,  # noqa: E731
                             'ouster_stamp': pair.ouster_stamp, 'zed_stamp': pair.zed_stamp}
    summary: dict[str, Any] = {'score': score, 'frames': len(scored), **_stats([p.score for p in scored]),
               'worst': [describe(p) for p in ranked[:extremes]],
               'best': [describe(p) for p in ranked[::-1][:extremes]],
               'lateral_position': {}, 'bands': {}, 'rows': rows_of(frames)}
    for sensor in ('ouster', 'zed'):
        points = [f.lateral for f in frames if f.sensor == sensor and f.rows]
        lateral = np.concatenate(points) if points else np.empty(0)
        summary['lateral_position'][sensor] = {'mean': float(lateral.mean()) if lateral.size else float('nan'),
                                               'std': float(lateral.std()) if lateral.size else float('nan')}
    for band, (low, high) in enumerate(DISTANCE_BANDS):
        summary['bands'][f'{low:g}-{high:g} m'] = _stats([value for p in scored if (value := p.bands[band]) is not None])
    summary['series'] = [(p.recorded_s, p.score) for p in scored]
    return summary


def rows_of(frames: list[FrameFigures]) -> dict[str, dict[str, int]]:
    """Per sensor: frames, frames with a line, centerline rows and how many of them lay in shadow."""
    out = {}
    for sensor in sorted({f.sensor for f in frames}):
        mine = [f for f in frames if f.sensor == sensor]
        out[sensor] = {'frames': len(mine), 'frames_with_line': sum(1 for f in mine if f.rows), 'rows': sum(f.rows for f in mine),
                       'rows_in_shadow': sum(f.rows_in_shadow for f in mine if f.rows_in_shadow is not None)}
    return out


def section_of(frames: list[FrameFigures]) -> dict[str, dict]:
    """Per sensor, how regular the windrow's section is along the row: the median over frames of
    the crest height and of its variation (crest_variation), with the 10th-90th percentiles.
    Compare with the simulated scenarios' figures (README) to see which accuracy row is yours."""
    out = {}
    for sensor in sorted({f.sensor for f in frames}):
        known = [f for f in frames if f.sensor == sensor and f.crest_variation is not None]
        if known:
            variations = [f.crest_variation for f in known if f.crest_variation is not None]
            heights = [f.crest_height for f in known if f.crest_height is not None]
            out[sensor] = {'frames': len(known), 'crest_height': float(np.median(heights)),
                           'crest_variation': float(np.median(variations)),
                           'crest_variation_p10_p90': [float(np.percentile(variations, 10)),
                                                       float(np.percentile(variations, 90))]}
    return out


def truth_of(frames: list[FrameFigures]) -> dict[str, dict]:
    """Per sensor, error against the bag's ground truth: overall and per distance band."""
    out = {}
    for sensor in sorted({f.sensor for f in frames}):
        known = [f for f in frames if f.sensor == sensor and f.errors is not None]
        if known:
            errors = [f.errors for f in known if f.errors is not None]
            out[sensor] = {**error_summary(errors, len(known)),
                           'bands': banded_summaries(errors, [f.forward for f in known], len(known))}
    return out


def summaries(frames: list[FrameFigures], scored: list[PairScore], score: str = 'paper') -> dict:
    """A bag's results under one setting: agreement (with the rows), truth and section."""
    return {'agreement': agreement_of(frames, scored, score), 'truth': truth_of(frames), 'section': section_of(frames)}


# The same summaries straight from lines (one bag read whole, as bag_lines gives them).
def agreement_summary(lines: list[FrameLine], score: str = 'paper', extremes: int = 3) -> dict:
    return agreement_of([frame_figures(f) for f in lines], pair_figures(lines, score), score, extremes)


def rows_summary(lines: list[FrameLine]) -> dict[str, dict[str, int]]:
    return rows_of([frame_figures(f) for f in lines])


def section_summary(lines: list[FrameLine]) -> dict[str, dict]:
    return section_of([frame_figures(f) for f in lines])


def truth_summary(lines: list[FrameLine]) -> dict[str, dict]:
    return truth_of([frame_figures(f) for f in lines])


def write_results_bag(destination: Path, bag: Path, lines: list[FrameLine], score: str = 'paper',
                      fmt: str = 'mcap', urdf_path: Path | None = None, node_name: str = topics.NODE_NAME) -> int:
    """The input clouds with the rig, each frame's centerline and markers as the node publishes
    them, and the pair scores, as a bag to open in Foxglove or RViz. Returns the number of result
    messages written."""
    types = bagwrite.TYPES
    by_stamp = {(f.sensor, round(f.stamp, 6)): f for f in lines}
    sensors = sorted({f.sensor for f in lines})
    written = 0
    clouds = BagClouds(bag, urdf_path)
    with bagwrite.open_bag(Path(destination), fmt) as out:
        for sensor in sensors:
            out.add(topics.of_node(topics.centerline(sensor), node_name), 'nav_msgs/msg/Path', bagwrite.qos(True, 10))
        out.add(topics.of_node(topics.MARKERS, node_name), 'visualization_msgs/msg/MarkerArray', bagwrite.qos(True, 10))
        out.add(topics.of_node(topics.AGREEMENT, node_name), 'std_msgs/msg/Float64', bagwrite.qos(True, 10))
        for cloud in clouds:
            if topics.TF_STATIC not in out.connections and clouds.tree is not None:  # known once reading has begun
                out.add_rig(clouds.tree, clouds.urdf_text, cloud.recorded_ns * 1e-9)
            if cloud.topic not in out.connections:
                out.add(cloud.topic, CLOUD_TYPE, bagwrite.qos(False, 10))
            out.write_raw(cloud.topic, cloud.recorded_ns, cloud.raw)
            frame = by_stamp.get((cloud.sensor, round(cloud.stamp, 6)))
            if frame is None:
                continue
            stamped = messages.header_at(types, cloud.stamp, 'base_link')
            out.write(topics.of_node(topics.centerline(cloud.sensor), node_name), cloud.recorded_ns,
                      messages.path(types, frame.line, stamped))
            out.write(topics.of_node(topics.MARKERS, node_name), cloud.recorded_ns, messages.marker_array(
                types, messages.centerline_markers(types, cloud.sensor, sensors.index(cloud.sensor), frame.line,
                                                   stamped, 0.5)))
            written += 2
        for ouster, zed in pairs(lines):
            value = paper_score_of(ouster, zed) if score == 'paper' else analyzer_score(zed.line, ouster.line)
            if value is not None:
                out.write(topics.of_node(topics.AGREEMENT, node_name), int(max(ouster.recorded_s, zed.recorded_s) * 1e9),
                          messages.float64(types, value))
                written += 1
        _copy_truth_and_pose(bag, out)
    return written


def _copy_truth_and_pose(bag: Path, out: bagwrite.BagOutput) -> None:
    """The simulator's ground-truth Paths of the input and the vehicle's pose (any pose topic:
    windrow_centerline_map reads it), as they are (to see the lines against them, and to map them)."""
    with open_reader(bag) as reader:
        kept = [c for c in reader.connections if c.topic in (topics.TRUTH, *topics.TRUTH_EDGES)
                or (c.msgtype in (*POSE_TYPES, 'sensor_msgs/msg/Imu') and (c.msgtype != 'tf2_msgs/msg/TFMessage'
                                                                           or c.topic == TF_TOPIC))]
        for connection in kept:
            out.add(connection.topic, connection.msgtype, bagwrite.qos(True, 10))
        for topic, recorded_ns, raw in raw_messages(reader, kept):
            out.write_raw(topic, recorded_ns, raw)


def combined_rmse(result: dict) -> float:
    """Ground-truth RMSE over the sensors, or NaN without truth."""
    rows = [row for row in result['truth'].values() if math.isfinite(row['rmse'])]
    return float(np.sqrt(np.mean([row['rmse'] ** 2 for row in rows]))) if rows else float('nan')


def rank(results: list[dict], combos: list[dict]) -> list[tuple[int, float, float, dict]]:
    """Per settings: mean over the bags of ground-truth RMSE and agreement; by RMSE where known."""
    rows = []
    for index, values in enumerate(combos):
        mine = [r for r in results if r['values'] == values]
        rmse = float(np.nanmean([combined_rmse(r) for r in mine])) if any(r['truth'] for r in mine) else float('nan')
        score = float(np.nanmean([r['agreement']['mean'] for r in mine]))
        rows.append((index, rmse, score, values))
    has_truth = any(math.isfinite(row[1]) for row in rows)
    return sorted(rows, key=lambda row: (row[1] if has_truth else -row[2]))
