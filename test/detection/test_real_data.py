"""The two real frames (Ouster and ZED, one scene) with the msa calibration."""

from __future__ import annotations

import numpy as np
import pytest

from windrow_centerline.detection.agreement import paper_score
from windrow_centerline.detection.grid import region_points
from windrow_centerline.detection.lending import GroundLender
from windrow_centerline.io.pcd import read_pcd
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.settings import DetectorSettings

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_real_data')

FRAMES = {'ouster': ('ouster_frame_000.pcd', 'os_sensor', 34_603),
          'zed': ('zed2i_frame_000.pcd', 'zed_left_camera_frame', 65_390)}


@pytest.fixture(scope='module')
def frames(real_dir):
    """Per sensor: (the detector's centerline, the cloud's points near the grid in base_link)."""
    tree = load_urdf(real_dir / 'vario700_sensorrig_msa.urdf')
    out = {}
    base, lender = DetectorSettings(), GroundLender()  # the Ouster first: it lends the ZED its ground
    for sensor, (name, frame, count) in FRAMES.items():
        cloud = read_pcd(real_dir / name)
        assert cloud.layout.n_points == count
        mount, points, settings = tree.transform('base_link', frame), cloud.xyz(), base.for_sensor(sensor)
        out[sensor] = (lender.detect(points, mount, base, sensor, 0.0).centerline, region_points(points, mount, settings))
    return out


@pytest.fixture(scope='module')
def lines(frames):
    return {sensor: line for sensor, (line, _) in frames.items()}


def half_height_middle(lateral: np.ndarray, height: np.ndarray) -> float:
    """Midway between the two places where a row's height profile (medians of 0.1 m strips)
    crosses half way from the ground (the outer strips) to its top: a centre found without
    the detector."""
    edges = np.arange(-2.0, 2.01, 0.1)
    strip = np.digitize(lateral, edges) - 1
    centres = edges[:-1] + 0.05
    profile = np.array([np.median(height[strip == i]) for i in range(centres.size)])
    ground = np.median(np.r_[profile[:5], profile[-5:]])
    half = (ground + profile.max()) / 2
    left = right = int(np.argmax(profile))
    while profile[left - 1] > half:
        left -= 1
    while profile[right + 1] > half:
        right += 1
    left_edge = np.interp(half, profile[left - 1:left + 1], centres[left - 1:left + 1])
    right_edge = np.interp(half, profile[right:right + 2][::-1], centres[right:right + 2][::-1])
    return float(left_edge + right_edge) / 2


@pytest.mark.parametrize('sensor', FRAMES)
def test_centerline_lies_inside_the_windrow(frames, sensor):
    # The README of the data: one windrow about 0.4 m high, its centre from x = +0.1 m at 4.5 m
    # ahead to +0.5 m at 9.5 m; its section is 1.4-1.6 m wide at half height and not symmetric
    # (flat-topped, leaning), so a centre is only defined to a few cm: each row's centroid and
    # the line must lie within 0.1 m of the middle of the half-height width (measured: the row
    # centroids 0.5-7 cm off it, row_centroid cells up to 9.4 cm).
    line, region = frames[sensor]
    np.testing.assert_array_equal(line.rows, np.arange(6))  # every row, each read where its points lie
    assert np.all((line.forward > 4.0 + line.rows) & (line.forward < 5.0 + line.rows)), line.forward
    in_row = [(region.forward >= 4.0 + row) & (region.forward < 5.0 + row) for row in line.rows]
    middle = np.array([half_height_middle(region.lateral[row], region.height[row]) for row in in_row])
    assert 0.0 < middle[0] < 0.2 and 0.4 < middle[-1] < 0.6, middle  # the README's description
    assert np.max(np.abs(line.lateral_raw - middle)) < 0.1, (line.lateral_raw, middle)
    assert np.max(np.abs(line.lateral - middle)) < 0.1, (line.lateral, middle)
    # the windrow drifts steadily to +x, by less than a centimetre over its last metre (the Ouster's
    # rows 8.5 -> 9.5 m: +0.7 cm; the ZED's centroids there -0.8 cm): no step back beyond that
    assert np.all(np.diff(line.lateral) > -0.01) and line.lateral[-1] - line.lateral[0] > 0.3, line.lateral


def test_sensors_agree_as_in_the_paper(lines):
    score = paper_score(lines['ouster'], lines['zed'])
    assert score is not None and score >= 0.95
    # Both from one scene: the offset is the calibration's, 2-4 cm (ZED sees it further left).
    offset = float(np.mean(lines['ouster'].lateral - lines['zed'].lateral))
    assert 0.01 < offset < 0.05
