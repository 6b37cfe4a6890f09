"""The row noise (detection/noise.py): each row centroid's sigma, and the fit weighing rows by it."""

from __future__ import annotations

from dataclasses import replace
import math

from detection_scenes import run
import numpy as np
import pytest

from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.detection.fit import MAX_RELATIVE_NOISE, fit_line
from windrow_centerline.detection.noise import row_sigmas
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.synthetic import RidgeScene


def test_fit_weighs_each_row_by_its_noise_and_gives_its_sigma():
    # Rows 4.5-9.5 m on a straight windrow, the 9.5 m one 6 cm off. A LiDAR's rows all have
    # row_sigma; a stereo camera's 9.5 m row has sqrt(9.5 / 5) = 1.38 times it: 1 / 1.9 of the
    # weight, so it bends the line less. A row's noise counts at most MAX_RELATIVE_NOISE (2) times.
    forward = np.arange(4.5, 10.0, 1.0)
    raw = np.where(forward > 9.0, 0.06, 0.0)
    line = Centerline(rows=np.arange(6), forward=forward, lateral=raw, height=np.full(6, 0.4), lateral_raw=raw,
                      forward_axis='y', forward_raw=forward, point_count=np.full(6, 200.0),
                      crest=np.full(6, 0.4))
    settings = DetectorSettings(centerline_fit='line', fit_residual_sigma=0.0)
    lidar, stereo = fit_line(line, settings), fit_line(line, replace(settings, stereo=True))
    np.testing.assert_allclose(lidar.sigma, settings.row_sigma)
    np.testing.assert_allclose(stereo.sigma, row_sigmas(line, settings.row_sigma, stereo=True))
    assert stereo.sigma[-1] == pytest.approx(settings.row_sigma * math.sqrt(9.5 / 5.0))
    assert abs(stereo.lateral[0]) < 0.8 * abs(lidar.lateral[0]) and abs(stereo.lateral[0]) > 0
    # the weights the fit takes, by hand: 1 / (range / 5 m) past 5 m
    weights = 1.0 / np.minimum(stereo.sigma / settings.row_sigma, MAX_RELATIVE_NOISE) ** 2
    np.testing.assert_allclose(weights, [1, 1 / 1.1, 1 / 1.3, 1 / 1.5, 1 / 1.7, 1 / 1.9], rtol=1e-9)
    # a row of 5 points (sqrt(30 / 5) = 2.4 times row_sigma, with the range 3.4) counts as twice: a quarter
    sparse = replace(line, point_count=np.where(forward > 9.0, 5.0, 200.0))
    assert fit_line(sparse, replace(settings, stereo=True)).sigma[-1] == pytest.approx(
        settings.row_sigma * math.sqrt(6.0 * 1.9))
    capped = fit_line(sparse, replace(settings, stereo=True))
    assert abs(capped.lateral[0]) < abs(stereo.lateral[0])
    # 1 cm off instead, within the Huber limit (1.345 cm), the fit is weighted least squares
    small = np.where(forward > 9.0, 0.01, 0.0)
    by_hand = np.polyval(np.polyfit(forward, small, 1, w=np.sqrt(weights)), forward)  # polyfit weighs residuals
    fitted = fit_line(replace(line, lateral=small, lateral_raw=small), replace(settings, stereo=True))
    np.testing.assert_allclose(fitted.lateral, by_hand, atol=1e-12)
    # the paper's moving average gives the rows their sigma too (they reach the controller)
    assert fit_line(line, DetectorSettings.paper()).sigma is not None
    assert run(RidgeScene().lattice(0.05, 0.05), DetectorSettings()).centerline.sigma.shape == (6,)
