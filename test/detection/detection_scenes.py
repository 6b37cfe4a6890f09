"""What the detection stages' tests share: the settings they run with, and one way to run the detector."""

from __future__ import annotations

from typing import Any

import numpy as np

from windrow_centerline.detection.detector import Detection, detect
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.settings import DetectorSettings

IDENTITY = RigidTransform.identity()
DEFAULT = DetectorSettings.paper()
ROW_CENTRES = np.arange(4.5, 10.0, 1.0)  # rows 4-5 ... 9-10 m; the 7th (10-11) only gets y == 10
POINTS = DetectorSettings()  # the defaults: row_centroid points
CELLS = DetectorSettings(row_centroid='cells')


def run(points: np.ndarray, settings: DetectorSettings = DEFAULT, transform: RigidTransform = IDENTITY) -> Detection:
    return detect(points.astype(np.float32), transform, settings)


def counting(monkeypatch: Any, module: Any, name: str) -> list:
    """Calls of ``module.name`` from now on, one entry each."""
    calls, real = [], getattr(module, name)
    monkeypatch.setattr(module, name, lambda *args, **kwargs: calls.append(1) or real(*args, **kwargs))
    return calls
