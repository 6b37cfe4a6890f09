"""The two real frames (Ouster and ZED, one scene) with the msa calibration."""

from __future__ import annotations

import numpy as np
import pytest

from windrow_centerline.agreement import paper_score
from windrow_centerline.detector import detect
from windrow_centerline.params import DetectorSettings
from windrow_centerline.pcd import read_pcd
from windrow_centerline.urdf import load_urdf

FRAMES = {'ouster': ('ouster_frame_000.pcd', 'os_sensor', 34_603),
          'zed': ('zed2i_frame_000.pcd', 'zed_left_camera_frame', 65_390)}


@pytest.fixture(scope='module')
def lines(real_dir):
    tree = load_urdf(real_dir / 'vario700_sensorrig_msa.urdf')
    out = {}
    for sensor, (name, frame, count) in FRAMES.items():
        cloud = read_pcd(real_dir / name)
        assert cloud.layout.n_points == count
        out[sensor] = detect(cloud.xyz(), tree.transform('base_link', frame), DetectorSettings()).centerline
    return out


@pytest.mark.parametrize('sensor', FRAMES)
def test_centerline_lies_inside_the_windrow(lines, sensor):
    # The README of the data: centre from x = +0.1 m at 4.5 m ahead to +0.5 m at 9.5 m, windrow
    # about 0.4 m high. A 0.4 m cell allows +-0.1 m about that straight line (half a cell
    # of quantization; the paper's moving average adds its end-row pull on a line of slope 0.08).
    line = lines[sensor]
    np.testing.assert_allclose(line.forward, np.arange(4.5, 10.0, 1.0))
    expected = 0.1 + (line.forward - 4.5) * 0.08
    assert np.max(np.abs(line.lateral_raw - expected)) < 0.1
    assert np.max(np.abs(line.lateral - expected)) < 0.1
    assert np.all(np.diff(line.lateral) > 0), 'the windrow drifts steadily to +x'


def test_sensors_agree_as_in_the_paper(lines):
    score = paper_score(lines['ouster'], lines['zed'])
    assert score is not None and score >= 0.95
    # Both from one scene: the offset is the calibration's, 2-4 cm (ZED sees it further left).
    offset = float(np.mean(lines['ouster'].lateral - lines['zed'].lateral))
    assert 0.01 < offset < 0.05
