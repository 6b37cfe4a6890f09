"""The fit stage (detection/fit.py): the moving average and the robust polynomial through the row centroids."""

from __future__ import annotations

import math

from detection_scenes import counting, run
import numpy as np
import pytest

from windrow_centerline.detection import fit as fit_module
from windrow_centerline.detection.fit import moving_average, robust_polyfit
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.synthetic import RidgeScene


def test_yawed_ridge_end_rows_carry_the_moving_average_bias():
    # A straight ridge at 5 degrees: row centroids follow it; the shrinking-window average keeps
    # the interior rows on the line but pulls the first/last rows by one row of slope
    # (window 5, first row averages rows 0-2 = the value at row 1): 1.0 m * tan(5 deg) = 8.7 cm.
    heading = math.radians(5.0)
    scene = RidgeScene(offset=-0.5, heading=heading, width=1.6)
    line = run(scene.lattice(0.05, 0.05)).centerline
    truth = scene.centre(line.forward)
    slope = math.tan(heading)
    assert np.max(np.abs(line.lateral_raw - truth)) < 0.1  # cell quantization only
    bias = moving_average(truth, 5) - truth
    np.testing.assert_allclose(bias[[0, -1]], [slope * 1.0, -slope * 1.0], atol=1e-9)
    np.testing.assert_allclose(bias[[1, -2]], [slope * 0.5, -slope * 0.5], atol=1e-9)
    np.testing.assert_allclose(bias[2:-2], 0.0, atol=1e-9)
    end_error = line.lateral[[0, -1]] - truth[[0, -1]]
    np.testing.assert_allclose(end_error, [slope, -slope], atol=0.05)


@pytest.mark.parametrize('fit', ['line', 'quadratic'])
def test_robust_fit_has_no_end_row_bias_on_a_heading(fit):
    heading = math.radians(5.0)
    scene = RidgeScene(offset=-0.5, heading=heading, width=1.6)
    settings = DetectorSettings.paper(centerline_fit=fit)
    line = run(scene.lattice(0.05, 0.05), settings).centerline
    # the paper's moving average is off by tan(5 deg) = 8.7 cm at the end rows (test above)
    assert np.max(np.abs(line.lateral - scene.centre(line.forward))) < 0.01


def test_curve_is_followed_by_the_quadratic():
    scene = RidgeScene(offset=0.1, curvature=0.02, width=1.6)
    truth = scene.centre
    paper = run(scene.lattice(0.05, 0.05)).centerline
    fitted = run(scene.lattice(0.05, 0.05), DetectorSettings.paper(centerline_fit='quadratic')).centerline
    assert np.max(np.abs(fitted.lateral - truth(fitted.forward))) < 0.015
    assert np.max(np.abs(paper.lateral - truth(paper.forward))) > 0.05


def test_robust_fit_is_not_bent_by_one_bad_row():
    scene = RidgeScene(offset=0.0, width=1.6)
    points = scene.lattice(0.05, 0.05)
    # a bale-sized heap 1.2 m to the right in the 6-7 m row drags that row's centroid over
    heap = RidgeScene(offset=1.4, width=0.8, height=0.9, ridge_start=6.1, ridge_end=6.9).lattice(0.05, 0.05)
    points = np.vstack([points, heap[heap[:, 2] > 0]])
    settings = DetectorSettings.paper(centerline_fit='line', fit_residual_sigma=0.0)
    line = run(points, settings).centerline
    bad = line.forward == 6.5
    assert abs(line.lateral_raw[bad][0]) > 0.08
    np.testing.assert_allclose(line.lateral, 0.0, atol=0.02)


def test_few_rows_fall_back_to_a_line_or_the_centroids():
    short = RidgeScene(offset=0.2, forward_span=(2.0, 6.0)).lattice(0.05, 0.05)  # rows 4.5 and 5.5
    line = run(short, DetectorSettings.paper(centerline_fit='quadratic')).centerline
    np.testing.assert_allclose(line.lateral, line.lateral_raw, atol=1e-9)
    single = RidgeScene(offset=0.2, forward_span=(2.0, 5.0)).lattice(0.05, 0.05)
    assert len(run(single, DetectorSettings.paper(centerline_fit='line')).centerline) == 1


@pytest.mark.parametrize(('values', 'window', 'expected'), [
    ([1.0, 2.0], 5, [1.0, 2.0]),  # fewer than three: unchanged
    ([0.0, 3.0, 6.0, 9.0], 3, [1.5, 3.0, 6.0, 7.5]),
    ([0.0, 3.0, 6.0, 9.0], 2, [1.5, 3.0, 6.0, 7.5]),  # even window widened to 3
    ([0.0, 3.0, 6.0, 9.0, 12.0], 5, [3.0, 4.5, 6.0, 7.5, 9.0]),
    ([1.0, 5.0, 2.0], 1, [1.0, 5.0, 2.0]),
])
def test_moving_average(values, window, expected):
    np.testing.assert_allclose(moving_average(np.array(values), window), expected)


@pytest.mark.parametrize('degree', [1, 2])
def test_robust_fit_solves_as_least_squares_and_survives_rows_at_one_position(degree):
    rng = np.random.default_rng(3)
    x = np.linspace(4.5, 9.5, 6)
    y = 0.1 + 0.02 * x - (0.003 * x * x if degree == 2 else 0.0) + rng.normal(0, 1e-3, x.size)
    # no row beyond the 1 cm floor of the reweighting: the plain least-squares polynomial
    np.testing.assert_allclose(robust_polyfit(x, y, degree), np.polyfit(x, y, degree), atol=1e-9)
    # every row at one forward position: the normal equations are singular, the minimum-norm answer
    flat = robust_polyfit(np.full(5, 6.5), np.full(5, 0.2), degree)
    assert np.all(np.isfinite(flat)) and np.polyval(flat, 6.5) == pytest.approx(0.2)


@pytest.mark.parametrize('bad_row', [False, True])
def test_robust_fit_stops_once_its_weights_repeat(monkeypatch, bad_row):
    # Weights that repeat give the same coefficients again, so the fit stops there: its answer
    # is that of every iteration run (np.array_equal never true runs them all).
    rng = np.random.default_rng(5)
    x = np.linspace(4.5, 9.5, 8)
    y = 0.1 + 0.02 * x + rng.normal(0, 0.005, x.size)
    y[3] += 0.3 if bad_row else 0.0
    fits = counting(monkeypatch, fit_module, '_weighted_polyfit')
    stopped = robust_polyfit(x, y, 2, iterations=6)
    n_stopped = len(fits)
    monkeypatch.setattr(np, 'array_equal', lambda *args, **kwargs: False)
    every = robust_polyfit(x, y, 2, iterations=6)
    np.testing.assert_array_equal(stopped, every)
    assert len(fits) - n_stopped == 7
    # clean rows keep the first fit's weights (all 1): one fit; a bad row's weight moves with every fit
    assert n_stopped == (7 if bad_row else 1)
