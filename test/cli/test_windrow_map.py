"""windrow_centerline_map (cli/windrow_map.py): a simulated slice with its GNSS/INS mapped, from
its clouds and from a results bag; the real frame pair, which has no pose; its output never over an input."""

from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pymap3d
import pytest


def map_command(*args: object) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'windrow_centerline.cli.windrow_map', *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def test_a_simulated_drive_mapped_from_its_clouds(slices, tmp_path):
    result = map_command(slices['mcap']['path'], '--out', tmp_path / 'map', '--cluster', 'none')
    assert result.returncode == 0, result.stderr
    assert 'pose: /novatel/oem7/odom (nav_msgs/msg/Odometry)' in result.stdout
    summary = json.loads((tmp_path / 'map' / 'map.json').read_text())
    clouds = slices['mcap']['frames']
    frames = summary['frames']
    assert sum(frames['placed'].values()) + sum(frames['skipped'].values()) == clouds['ouster'] + clouds['zed']
    assert clouds['gnss'] > 20  # 20 Hz over the slice
    assert set(summary['consistency']) == {'ouster', 'zed'}
    for sensor in ('ouster', 'zed'):
        assert 0 < summary['consistency'][sensor]['all']['rmse_m'] < 0.03
    # the map against the truth placed with the true pose: over 1.2 s the GNSS/INS error (1 cm, and
    # 0.1 deg x 8 m, each wandering over 10 s) stays as it is, so a few cm; a wrong turn would be metres
    assert summary['map_against_truth']['rmse_m'] < 0.05
    assert (tmp_path / 'map' / 'map.png').stat().st_size > 10_000
    rows = (tmp_path / 'map' / 'map.csv').read_text().splitlines()
    # the 1.2 s slice's 4 m of windrow, its rows (ZED's among them) scattered 2.5 cm: points 0.5 m apart
    assert rows[0] == 'station_m,offset_m,east_m,north_m,up_m,rows' and len(rows) > 5
    assert 'each the median of' in result.stdout
    collection = json.loads((tmp_path / 'map' / 'map.geojson').read_text())
    assert 'local frame' in collection['properties']['coordinates']  # an odometry pose: not WGS84


def test_a_fix_pose_gives_wgs84_and_the_same_map(slices, tmp_path):
    bag = slices['mcap']['path']
    result = map_command(bag, '--out', tmp_path / 'fix', '--pose-topic', '/novatel/oem7/fix', '--cluster', 'none')
    assert result.returncode == 0, result.stderr
    assert 'heading from /novatel/oem7/imu/data' in result.stdout
    collection = json.loads((tmp_path / 'fix' / 'map.geojson').read_text())
    assert 'coordinates' not in collection['properties']
    windrow = np.array(collection['features'][0]['geometry']['coordinates'])
    assert collection['features'][0]['properties']['name'] == 'windrow map'
    # longitude, latitude near the simulated datum (RFC 7946 order), within the drive's few metres
    from windrow_centerline.sim.gnss import DATUM  # noqa: PLC0415

    east, north, _ = pymap3d.geodetic2enu(windrow[:, 1], windrow[:, 0], windrow[:, 2], DATUM.latitude, DATUM.longitude,
                                          DATUM.altitude)
    assert np.all(np.abs(east) < 5) and np.all((north > 0) & (north < 20))
    summary = json.loads((tmp_path / 'fix' / 'map.json').read_text())
    assert summary['map_against_truth']['rmse_m'] < 0.05


def test_a_results_bag_gives_the_lines(slices, tmp_path):
    from windrow_centerline.evaluation.bags import bag_lines, write_results_bag  # noqa: PLC0415
    from windrow_centerline.settings import DetectorSettings  # noqa: PLC0415

    bag = Path(slices['mcap']['path'])
    write_results_bag(tmp_path / 'results', bag, bag_lines(bag, DetectorSettings()))
    result = map_command(bag, '--results', tmp_path / 'results', '--out', tmp_path / 'map')
    assert result.returncode == 0, result.stderr
    from_clouds = map_command(bag, '--out', tmp_path / 'clouds', '--cluster', 'none')
    first, second = (json.loads((tmp_path / name / 'map.json').read_text()) for name in ('map', 'clouds'))
    assert first['frames']['placed'] == second['frames']['placed']
    # the results bag carries the drive's pose too: it maps on its own
    alone = map_command(tmp_path / 'results', '--results', tmp_path / 'results', '--out', tmp_path / 'alone')
    assert alone.returncode == 0 and 'pose: /novatel/oem7/odom' in alone.stdout, alone.stderr
    assert from_clouds.returncode == 0, from_clouds.stderr
    # the same lines (stamps through the Path headers' nanoseconds)
    assert first['consistency']['zed']['all']['rmse_m'] == pytest.approx(second['consistency']['zed']['all']['rmse_m'], rel=1e-6)


def test_the_real_pair_has_no_pose_and_says_what_a_bag_needs(slices, tmp_path):
    result = map_command(slices['real']['path'], '--out', tmp_path / 'map')
    assert result.returncode == 2
    assert 'the bag has no pose: looked for nav_msgs/msg/Odometry' in result.stderr
    assert 'sensor_msgs/msg/NavSatFix' in result.stderr and '/novatel/oem7/odom' in result.stderr
    assert not (tmp_path / 'map').exists()


def test_the_output_is_never_an_input(slices, tmp_path):
    bag = Path(slices['mcap']['path'])
    before = sorted(p.name for p in bag.iterdir())
    for out in (bag, bag / 'map'):
        result = map_command(bag, '--out', out)
        assert result.returncode == 2 and 'would write into the input' in result.stderr
    assert sorted(p.name for p in bag.iterdir()) == before
    result = map_command(bag, '--results', bag, '--out', tmp_path / 'x')
    assert result.returncode == 2 and 'has no centerlines' in result.stderr


def test_the_check_sets_the_truth_free_figure_beside_the_truth(slices, tmp_path):
    result = subprocess.run([sys.executable, '-m', 'windrow_centerline.cli.map_check', slices['mcap']['path'],
                             '--sweep', 'row_centroid=points,cells', '--cluster', 'none', '--json', tmp_path / 'c.json'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode in (0, 1), result.stderr  # 1: the rankings disagree, which this slice does not judge
    report = json.loads((tmp_path / 'c.json').read_text())
    drive = report['drives'][slices['mcap']['path']]
    assert set(drive['truth_rmse_m']) == {'ouster', 'zed'} and 0 < drive['consistency_m']['zed'] < 0.05
    assert len(report['settings']) == 2 and 'truth-free pick' in result.stdout
    # the real pair: no truth and no pose; said, not guessed
    result = subprocess.run([sys.executable, '-m', 'windrow_centerline.cli.map_check', slices['real']['path']],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and 'no pose' in result.stderr


def test_no_map_says_why_the_frames_gave_no_point():
    sys.path.insert(0, str(Path(__file__).parents[1] / 'evaluation'))
    from test_mapping import drive, frames  # noqa: PLC0415

    from windrow_centerline.cli.windrow_map import no_map_reason  # noqa: PLC0415
    from windrow_centerline.evaluation.mapping import StampedLine, map_drive  # noqa: PLC0415

    track = drive(speed=20 / 3.6)
    thin = [StampedLine(f.sensor, f.stamp, f.line[::4]) for f in frames(track, 0.01, rate=0.5)]
    assert no_map_reason(map_drive(track, thin)).startswith('15 frames placed, their rows 2.78 m apart along the drive')
    outside = [StampedLine('ouster', 500.0, thin[0].line)]
    assert no_map_reason(map_drive(track, outside)) == 'no frame could be placed (1 skipped outside the pose)'
