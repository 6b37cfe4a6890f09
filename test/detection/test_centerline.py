"""The centerline one cloud gives (detection/centerline.py): its points in the target frame, and rows taken from it."""

from __future__ import annotations

import numpy as np

from windrow_centerline.detection.centerline import Centerline


def three_rows(forward_axis: str = 'y') -> Centerline:
    return Centerline(rows=np.array([0, 2, 5]), forward=np.array([4.5, 6.5, 9.5]), lateral=np.array([0.1, 0.2, 0.3]),
                      height=np.array([0.4, 0.5, 0.6]), lateral_raw=np.array([0.11, 0.21, 0.31]), forward_axis=forward_axis,
                      sigma=np.array([0.01, 0.02, 0.03]))


def test_points_put_lateral_and_forward_on_the_target_frames_axes():
    np.testing.assert_array_equal(three_rows('y').xyz(), [[0.1, 4.5, 0.4], [0.2, 6.5, 0.5], [0.3, 9.5, 0.6]])
    np.testing.assert_array_equal(three_rows('x').xyz(), [[4.5, 0.1, 0.4], [6.5, 0.2, 0.5], [9.5, 0.3, 0.6]])


def test_taking_rows_keeps_every_array_row_for_row_and_leaves_the_absent_ones_absent():
    taken = three_rows().take(np.array([True, False, True]))
    assert len(taken) == 2 and taken.rows.tolist() == [0, 5]
    np.testing.assert_array_equal(taken.lateral_raw, [0.11, 0.31])
    np.testing.assert_array_equal(taken.sigma, [0.01, 0.03])
    assert taken.crest is None and taken.neighbours is None


def test_an_empty_line_has_no_points_on_either_axis():
    for axis in ('x', 'y'):
        empty = Centerline.empty(axis)
        assert len(empty) == 0 and empty.xyz().shape == (0, 3) and empty.forward_axis == axis
        assert len(empty.take(np.zeros(0, dtype=bool))) == 0
