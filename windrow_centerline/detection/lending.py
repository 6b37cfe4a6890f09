"""A LiDAR's ground lent to the stereo clouds (ground_model lidar_rows).

Far stereo rows are too blurred to give the ground's tilt row by row (README, Accuracy), but
the ground is the same ground for every sensor on the rig: the latest LiDAR cloud's row tilts
(Detection.row_tilt: each row's ground slope against its own mean, so a calibration roll
between the sensors does not carry over) tilt the stereo cloud's shared cross slope.
"""

from __future__ import annotations

import numpy as np

from windrow_centerline.choices import GroundModel
from windrow_centerline.detection.detector import Detection, detect
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.settings import DetectorSettings

# A LiDAR cloud lends to stereo clouds stamped at most this far from it [s]: one and a half
# frames of a 10 Hz LiDAR; at 10 km/h the vehicle moves 0.4 m meanwhile, under half a row.
LEND_MAX_AGE = 0.15


class GroundLender:
    """The latest LiDAR cloud's row tilts, for the stereo clouds stamped near it."""

    def __init__(self) -> None:
        self._stamp: float | None = None
        self._tilt: np.ndarray | None = None
        self.lent_last = False  # whether the last cloud through detect() was lent a ground

    def detect(self, points: np.ndarray, transform: RigidTransform, settings: DetectorSettings, sensor: str,
               stamp: float, **options) -> Detection:
        """The detector on a cloud of ``sensor`` stamped ``stamp``, with that sensor's settings
        (``settings.for_sensor``), lent the LiDAR ground it is due, and kept to lend if it is a
        LiDAR's. ``options``: detect()'s (timings, with_ridge, prior)."""
        lent = self.tilt_for(settings, sensor, stamp)
        detection = detect(points, transform, settings.for_sensor(sensor), lent_tilt=lent, **options)
        self.keep(settings, sensor, stamp, detection)
        self.lent_last = lent is not None
        return detection

    def tilt_for(self, settings: DetectorSettings, sensor: str, stamp: float) -> np.ndarray | None:
        """What a cloud of ``sensor`` stamped ``stamp`` is lent: None for a LiDAR, without a
        recent LiDAR cloud, or when the grid has changed since (its rows would not match)."""
        if sensor not in settings.stereo_sensors or self._tilt is None or self._stamp is None:
            return None
        if abs(stamp - self._stamp) > LEND_MAX_AGE or self._tilt.shape != (settings.forward_cells,):
            return None
        return self._tilt

    def keep(self, settings: DetectorSettings, sensor: str, stamp: float, detection: Detection) -> None:
        """Remember a LiDAR cloud's row tilts (stereo clouds are not kept: they have none to lend)."""
        if sensor not in settings.stereo_sensors and detection.row_tilt is not None:
            self._stamp, self._tilt = stamp, detection.row_tilt

    def ground_note(self, settings: DetectorSettings) -> str:
        """The ground model the last cloud was detected with (``settings``: its sensor's), and
        whether a LiDAR lent it."""
        if settings.ground_model != GroundModel.LIDAR_ROWS:
            return settings.ground_model
        return ('lidar_rows (lent by a LiDAR)' if self.lent_last
                else f'lidar_rows (no LiDAR cloud within {LEND_MAX_AGE:g} s: grid_slope)')
