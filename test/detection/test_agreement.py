"""The agreement of two sensors' lines (detection/agreement.py), as the paper scores it."""

from __future__ import annotations

import numpy as np
import pytest

from windrow_centerline.detection.agreement import common_rows, lateral_on_line, mean_lateral_offset, paper_score
from windrow_centerline.detection.centerline import Centerline


def line(rows, lateral, forward=None) -> Centerline:
    rows = np.asarray(rows)
    forward = rows + 4.5 if forward is None else np.asarray(forward, dtype=np.float64)
    lateral = np.asarray(lateral, dtype=np.float64)
    return Centerline(rows=rows, forward=forward, lateral=lateral, height=np.zeros_like(lateral), lateral_raw=lateral)


def test_only_the_rows_both_lines_have_are_compared():
    a, b = line([0, 1, 2, 3], [0.1, 0.1, 0.1, 0.1]), line([2, 3, 4], [0.0, 0.0, 0.0])
    in_a, in_b = common_rows(a, b)
    assert a.rows[in_a].tolist() == b.rows[in_b].tolist() == [2, 3]
    assert mean_lateral_offset(a, b) == pytest.approx(0.1)
    assert paper_score(a, b) == pytest.approx(0.9)


def test_lines_without_a_common_row_have_no_score():
    assert paper_score(line([0, 1], [0.0, 0.0]), line([2, 3], [0.0, 0.0])) is None


def test_an_offset_either_way_scores_the_same():
    a, b = line([0, 1, 2], [0.2, 0.2, 0.2]), line([0, 1, 2], [0.0, 0.0, 0.0])
    assert paper_score(a, b) == pytest.approx(paper_score(b, a)) == pytest.approx(0.8)


def test_a_row_read_at_another_forward_position_is_compared_along_the_line():
    # both on the line lateral = 0.1 * forward; b reads each row 0.4 m further: no disagreement
    a = line([0, 1, 2], 0.1 * np.array([4.5, 5.5, 6.5]), [4.5, 5.5, 6.5])
    b = line([0, 1, 2], 0.1 * np.array([4.9, 5.9, 6.9]), [4.9, 5.9, 6.9])
    assert mean_lateral_offset(a, b) == pytest.approx(0.0, abs=1e-12)


def test_a_line_extends_beyond_its_ends_along_its_end_segments():
    a = line([0, 1, 2], [0.0, 0.1, 0.3], [4.0, 5.0, 6.0])
    np.testing.assert_allclose(lateral_on_line(a, np.array([3.0, 4.5, 7.0])), [-0.1, 0.05, 0.5])
    np.testing.assert_allclose(lateral_on_line(line([0], [0.25]), np.array([1.0, 9.0])), [0.25, 0.25])
