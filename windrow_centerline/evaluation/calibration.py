"""A stereo camera's mount calibrated against a LiDAR from the clouds of a drive (a bag, or
simulated frames): each cloud's ground plane and centerline, frame pairs by recording time, the
correction per pair and its median (detection/mount_correction.py), applied and estimated again;
with the agreement score and the ground offset before and after."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Iterable, Sequence

import numpy as np

from windrow_centerline.detection.agreement import PAIR_MAX_DIFF, paper_score
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.detector import detect
from windrow_centerline.detection.mount_correction import (
    CombinedCorrection,
    GroundPlane,
    MountCorrection,
    NoGround,
    PairEstimate,
    combine,
    ground_plane,
    pair_correction,
    refusals,
)
from windrow_centerline.errors import CalibrationError
from windrow_centerline.geometry import RigidTransform, rotation_vector
from windrow_centerline.io.bagread import BagCloud, pair_by_time
from windrow_centerline.settings import DetectorSettings

# Estimate, apply, estimate again: the second pass takes what the first left (the detector's grid
# moves with the mount); a third changed nothing more than 0.01 deg / 1 mm on the real pair.
PASSES = 2


@dataclass(frozen=True)
class CloudView:
    """What the calibration needs of one cloud: its line and ground plane in the target frame."""

    sensor: str
    recorded_s: float
    line: Centerline
    plane: GroundPlane | NoGround
    mount: RigidTransform  # the mount it was seen with
    frame_id: str  # the cloud's frame


def view_of(cloud: BagCloud, settings: DetectorSettings, mount: RigidTransform) -> CloudView:
    """``cloud`` through the detector (its sensor's settings, no ground lent: each sensor on its
    own) with ``mount``, and its ground beside that line."""
    sensor_settings = settings.for_sensor(cloud.sensor)
    line = detect(cloud.points, mount, sensor_settings, with_ridge=False, alpha=cloud.alpha).centerline
    return CloudView(cloud.sensor, cloud.recorded_ns * 1e-9, line, ground_plane(mount.apply(cloud.points), settings, line),
                     mount, cloud.frame_id)


def views_of(clouds: Iterable[BagCloud], settings: DetectorSettings, reference: str, stereo: str,
             correction: MountCorrection) -> list[CloudView]:
    """The views of the two sensors' clouds, the stereo ones seen with ``correction`` applied."""
    axes = (settings.lateral_axis_index, settings.forward_axis_index)
    out = []
    for cloud in clouds:
        if cloud.sensor == reference:
            out.append(view_of(cloud, settings, cloud.mount))
        elif cloud.sensor == stereo:
            out.append(view_of(cloud, settings, correction.corrected(cloud.mount, axes)))
    return out


def view_pairs(views: Sequence[CloudView], reference: str, stereo: str) -> list[tuple[CloudView, CloudView]]:
    """Each reference view with the stereo view nearest in recording time, within 50 ms."""
    a = [v for v in views if v.sensor == reference]
    b = [v for v in views if v.sensor == stereo]
    return [(a[i], b[j]) for i, j in pair_by_time([v.recorded_s for v in a], [v.recorded_s for v in b], PAIR_MAX_DIFF)]


@dataclass(frozen=True)
class AgreementFigures:
    """How well the two sensors agree over the pairs: medians."""

    pairs: int
    agreement: float  # the paper's score; NaN: no pair with common rows
    ground_offset: float  # stereo ground minus reference ground [m]; NaN: no pair with both planes
    lateral_offset: float  # stereo line minus reference line [m]


def estimates_of(pairs: Sequence[tuple[CloudView, CloudView]], settings: DetectorSettings) -> list[PairEstimate]:
    """Each pair's correction (and its offsets before it), the stereo camera at its mount as seen."""
    return [pair_correction(a.plane, b.plane, a.line, b.line, b.mount.translation, settings) for a, b in pairs]


def figures_of(pairs: Sequence[tuple[CloudView, CloudView]], estimates: Sequence[PairEstimate]) -> AgreementFigures:
    """The pairs' agreement and offsets (``estimates``: estimates_of the pairs)."""
    scores = [s for s in (paper_score(a.line, b.line) for a, b in pairs) if s is not None]
    ground = [e.ground_offset for e in estimates if e.correction is not None]
    lateral = [e.lateral_offset for e in estimates if e.correction is not None]

    def median(values: list[float]) -> float:
        return float(np.median(values)) if values else math.nan
    return AgreementFigures(len(pairs), median(scores), median(ground), median(lateral))


@dataclass(frozen=True, kw_only=True)
class Calibration:
    """The correction of the stereo camera's mount, with what it did."""

    correction: MountCorrection  # from the mount it started with
    uncertainty: np.ndarray  # standard error per component (mount_correction.COMPONENTS)
    pairs_used: int
    pairs_refused: dict[str, int]
    before: AgreementFigures
    after: AgreementFigures
    mount: RigidTransform  # the stereo camera's mount it started from (target <- camera)
    axes: tuple[int, int]  # the target frame's lateral and forward axis
    frame_id: str  # the stereo camera's frame

    @property
    def corrected_mount(self) -> RigidTransform:
        return self.correction.corrected(self.mount, self.axes)

    def lateral_at(self, forward: float) -> float:
        """How far the correction moves a ground point ``forward`` m ahead on the axis, laterally [m]
        (where the guidance reads the line: yaw and lateral at the camera are partly one)."""
        point = np.zeros(3)
        point[self.axes[1]] = forward
        return float((self.correction.motion(self.mount.translation, self.axes).apply(point) - point)[self.axes[0]])


def total_correction(start: RigidTransform, end: RigidTransform, axes: tuple[int, int]) -> MountCorrection:
    """The correction that takes mount ``start`` to ``end`` (about the camera at ``start``)."""
    rotation = end.rotation @ start.rotation.T
    vector = rotation_vector(rotation)
    shift = end.translation - start.translation
    lateral_axis, forward_axis = axes
    return MountCorrection(float(vector[forward_axis]), float(vector[lateral_axis]), float(vector[2]),
                           float(shift[lateral_axis]), float(shift[2]))


def _hint(refused: dict[str, int]) -> str:
    """What a user can do about the refusals: a start closer to the mount where the line or the
    ground missed the grid; a look at the camera where its ground scattered more than the limit."""
    hints = []
    if any('rows in both lines' in why or 'ground points' in why for why in refused):
        hints.append('a mount so far off that its line or ground misses the grid needs a closer start')
    if any('ground scatter' in why for why in refused):
        hints.append('the stereo ground scatters more than a camera at its specified depth noise does: '
                     'check its depth mode and confidence filter, or calibrate on flatter ground')
    return f" ({'; '.join(hints)})" if hints else ''


def calibrate(clouds_of: Callable[[], Iterable[BagCloud]], settings: DetectorSettings, reference: str = 'ouster',
              stereo: str = 'zed', passes: int = PASSES) -> Calibration:
    """Calibrate ``stereo`` against ``reference`` over the clouds ``clouds_of()`` gives (called
    once a pass, and once more for the figures after). Raises CalibrationError, saying why, when
    no pair gives a correction."""
    axes = (settings.lateral_axis_index, settings.forward_axis_index)
    correction = MountCorrection()
    before: AgreementFigures | None = None
    combined: CombinedCorrection | None = None
    start_mount: RigidTransform | None = None  # the stereo camera's mount as given
    for _ in range(passes):
        views = views_of(clouds_of(), settings, reference, stereo, correction)
        pairs = view_pairs(views, reference, stereo)
        if not pairs:
            counts = {sensor: sum(1 for v in views if v.sensor == sensor) for sensor in (reference, stereo)}
            msg = (f'no {reference} and {stereo} clouds within {PAIR_MAX_DIFF * 1000:.0f} ms of each other in '
                   f'recording time ({counts[reference]} {reference}, {counts[stereo]} {stereo} clouds)')
            raise CalibrationError(msg)
        estimates = estimates_of(pairs, settings)
        if before is None:
            before, start_mount, frame_id = figures_of(pairs, estimates), pairs[0][1].mount, pairs[0][1].frame_id
        step = combine(estimates)
        if step is None:
            refused = refusals(estimates)
            reasons = '; '.join(f'{n} {why}' for why, n in sorted(refused.items()))
            msg = f'no frame pair of {len(pairs)} gave a correction of the {stereo} mount: {reasons}{_hint(refused)}'
            raise CalibrationError(msg)
        combined = step
        assert start_mount is not None  # set with ``before``, from the first pass's pairs
        end_mount = step.correction.corrected(correction.corrected(start_mount, axes), axes)
        correction = total_correction(start_mount, end_mount, axes)
    if combined is None or before is None or start_mount is None:
        msg = f'calibration needs at least one pass, got passes={passes}'
        raise CalibrationError(msg)
    pairs = view_pairs(views_of(clouds_of(), settings, reference, stereo, correction), reference, stereo)
    after = figures_of(pairs, estimates_of(pairs, settings))
    return Calibration(correction=correction, uncertainty=combined.uncertainty, pairs_used=combined.pairs_used,
                       pairs_refused=combined.pairs_refused, before=before, after=after,
                       mount=start_mount, axes=axes, frame_id=frame_id)


__all__ = ['PASSES', 'Calibration', 'CloudView', 'AgreementFigures', 'calibrate', 'estimates_of', 'figures_of',
           'total_correction',
           'view_of', 'view_pairs', 'views_of']
