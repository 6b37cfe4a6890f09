"""windrow_centerline_benchmark on a PCD file, as a user times their own frames, and the C++
reference core it times beside ours (the reference's method, so the same line)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from windrow_centerline.cli.benchmark import STAGES
from windrow_centerline.detection.detector import detect
from windrow_centerline.evaluation import reference_core
from windrow_centerline.io.cloud import xyz_view
from windrow_centerline.io.pcd import read_pcd
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.params import DEFAULT_SENSOR_FRAMES
from windrow_centerline.ros.dds import loopback_environment
from windrow_centerline.settings import DetectorSettings

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_benchmark')


def benchmark(*args: str, cache=None) -> subprocess.CompletedProcess:
    env = loopback_environment()
    if cache is not None:
        env['XDG_CACHE_HOME'] = str(cache)
    return subprocess.run([sys.executable, '-m', 'windrow_centerline.cli.benchmark', *args], env=env,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope='module')
def program(tmp_path_factory):
    built, why_not = reference_core.build(tmp_path_factory.mktemp('cache'))
    if built is None:
        pytest.skip(f'the C++ reference core cannot be built here: {why_not}')
    return built


@pytest.mark.slow  # the C++ core compiled and timed
def test_a_pcd_file_timed_beside_the_reference(real_dir, tmp_path, program):
    out = tmp_path / 'figures.json'
    urdf = real_dir / 'vario700_sensorrig_msa.urdf'
    result = benchmark('--pcd', str(real_dir / 'ouster_frame_000.pcd'), '--frame', 'os_sensor', '--urdf', str(urdf),
                       '--repeats', '6', '--rounds', '2', '--json', str(out), cache=program.parent.parent)
    assert result.returncode == 0, result.stderr
    assert 'ouster_frame_000.pcd (34603 pts)' in result.stdout and 'core/C++' in result.stdout
    (figures,) = json.loads(out.read_text()).values()
    for stage in (*STAGES, 'core', 'callback', 'mount_check', 'paper', 'C++'):
        if stage == 'filter':  # a LiDAR's clouds are not filtered
            assert stage not in figures
            continue
        assert 0 < figures[stage]['median_ms'] <= figures[stage]['p90_ms'], (stage, figures[stage])
    ratio = figures['ratio_to_reference']
    assert ratio['core'] > 0 and ratio['paper'] > 0
    # less the centroid stage (its time is in every run): below the whole core, and printed
    assert 0 < ratio['core_without_centroid'] < ratio['core'] and 0 < ratio['paper_without_centroid'] < ratio['paper']
    assert 'The core less its centroid stage' in result.stdout
    # the paper settings and the reference are one method: the same line on the real frame
    assert figures['reference_agrees_m'] < 1e-6


@pytest.mark.slow  # the benchmark command run for each wrong input
def test_wrong_input_is_named(real_dir, tmp_path):
    pcd = str(real_dir / 'ouster_frame_000.pcd')
    result = benchmark('--pcd', pcd)
    assert result.returncode == 2 and '--pcd needs --frame' in result.stderr
    result = benchmark('--pcd', pcd, '--frame', 'camera_nowhere', '--no-reference')
    assert result.returncode == 2 and "'camera_nowhere'" in result.stderr, result.stderr
    result = benchmark('--pcd', str(tmp_path / 'missing.pcd'), '--frame', 'os_sensor', '--no-reference')
    assert result.returncode == 2 and 'missing.pcd' in result.stderr, result.stderr
    broken = tmp_path / 'broken.yaml'
    broken.write_text('windrow_centerline: [1, 2\n')
    result = benchmark('--pcd', pcd, '--frame', 'os_sensor', '--params', str(broken), '--no-reference')
    assert result.returncode == 2 and 'broken.yaml' in result.stderr, result.stderr
    assert not (tmp_path / 'figures.json').exists()


@pytest.mark.slow  # the C++ core compiled
@pytest.mark.parametrize('sensor, file', [('ouster', 'ouster_frame_000.pcd'), ('zed', 'zed2i_frame_000.pcd')])
def test_the_reference_core_is_the_paper_method(real_dir, program, sensor, file):
    cloud = read_pcd(real_dir / file)
    points = xyz_view(cloud.layout, cloud.data)
    for urdf in ('msa', 'kalibr'):
        transform = load_urdf(real_dir / f'vario700_sensorrig_{urdf}.urdf').transform('base_link',
                                                                                       DEFAULT_SENSOR_FRAMES[sensor])
        for settings in (DetectorSettings.paper(), DetectorSettings.paper(use_median=True, smoothing_window=4)):
            run = reference_core.run(program, points, transform, settings, 2)
            ours = detect(points, transform, settings)
            assert len(run.times_ms) == 2 and all(t > 0 for t in run.times_ms)
            np.testing.assert_allclose(ours.centerline.xyz(), run.line, atol=1e-6)
            assert run.ridge_point_count == len(ours.ridge_points)


def test_no_compiler_is_said(monkeypatch, tmp_path):
    monkeypatch.setenv('CXX', 'no-such-compiler-here')
    program, why_not = reference_core.build(tmp_path)
    assert program is None and 'no C++ compiler' in why_not
    assert os.listdir(tmp_path) == []
