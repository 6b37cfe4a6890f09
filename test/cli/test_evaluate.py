"""windrow_centerline_eval (cli/evaluate.py): bags evaluated and settings swept, in one process or on a Dask cluster."""

from __future__ import annotations

import csv
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from windrow_centerline.cli_support.arguments import params_file_values

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_evaluate')


def test_cluster_runs_equal_one_process(slices, tmp_path):
    pytest.importorskip('distributed', reason='Dask is not installed (requirements.txt pins it)')
    from windrow_centerline.cli.evaluate import main  # noqa: PLC0415

    bags = [slices['db3']['path'], slices['real']['path']]
    sweep = ['--sweep', 'height_threshold_percentile=0.4,0.6', 'centerline_fit=quadratic,moving_average']
    outputs = {}
    for cluster in ('none', 'local:2'):
        out = tmp_path / cluster.replace(':', '_')
        assert main([*bags, *sweep, '--cluster', cluster, '--chunk', '0.4', '--json', str(out.with_suffix('.json')),
                     '--best-params', str(out.with_suffix('.yaml'))]) == 0
        outputs[cluster] = (out.with_suffix('.json').read_text(), out.with_suffix('.yaml').read_text())
    assert outputs['none'] == outputs['local:2']  # numbers, ranking and the best params


def test_an_unreadable_bag_names_itself_and_the_rest_finishes(dask_runner, slices, tmp_path, capsys):
    import shutil  # noqa: PLC0415

    from windrow_centerline.cli.evaluate import main  # noqa: PLC0415

    damaged = tmp_path / 'damaged'
    shutil.copytree(slices['real']['path'], damaged)
    (storage,) = [p for p in damaged.iterdir() if p.suffix == '.mcap']
    storage.write_bytes(storage.read_bytes()[: storage.stat().st_size // 3])  # truncated on the way
    good = slices['db3']['path']
    out = tmp_path / 'results.json'
    assert main([good, str(damaged), '--cluster', 'local:2', '--json', str(out)]) == 2
    err = capsys.readouterr().err
    assert f'{damaged} left out' in err and 'on worker tcp://127.0.0.1' in err, err
    (result,) = json.loads(out.read_text())
    assert result['bag'] == good and result['agreement']['frames'] > 0


def eval_command(*args):
    return subprocess.run([sys.executable, '-m', 'windrow_centerline.cli.evaluate', *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.slow  # a long simulated drive rendered frame by frame
def test_sweep_picks_the_ground_model_on_sloped_ground(tmp_path):
    from windrow_centerline.sim.scenarios import build  # noqa: PLC0415
    from windrow_centerline.sim.slices import SliceOptions, write_scenario_slice  # noqa: PLC0415

    bag = tmp_path / 'slope'
    write_scenario_slice(bag, build('slope', 0.8, 2), 2, 'db3', options=SliceOptions(ouster_columns=512))
    best = tmp_path / 'best.yaml'
    result = eval_command(bag, '--sweep', 'ground_model=none,row_line', '--set', 'centerline_fit=quadratic',
                          '--best-params', best, '--json', tmp_path / 'sweep.json', '--csv', tmp_path / 'sweep.csv')
    assert result.returncode == 0, result.stderr
    chosen = params_file_values(best)
    assert chosen['ground_model'] == 'row_line' and chosen['centerline_fit'] == 'quadratic'
    rows = (tmp_path / 'sweep.csv').read_text().splitlines()
    assert len(rows) == 3 and rows[0].startswith('bag,settings,pairs')
    # the tail columns: on 6 % slope the paper's raw heights lean the line over 6 cm, the row line does not
    by_model = {json.loads(r['settings'])['ground_model']: r for r in csv.DictReader(rows)}
    assert int(by_model['none']['ouster_points_over_6cm']) > 0 and int(by_model['row_line']['ouster_points_over_6cm']) == 0
    assert float(by_model['row_line']['ouster_max_m']) < 0.06 < float(by_model['none']['ouster_max_m'])
    assert int(by_model['row_line']['ouster_points']) > 0
    # every cloud of the slice has truth: a row is a point scored; none of a clean slope's rows in shadow
    assert by_model['row_line']['ouster_rows'] == by_model['row_line']['ouster_points']
    assert by_model['row_line']['ouster_rows_in_shadow'] == '0' and by_model['row_line']['zed_rows'] == \
        by_model['row_line']['zed_points']
    # the windrow's crest as drawn, less up to the stubble's 4 cm the ground line rides on; its variation a share
    drawn = build('slope', 0.8, 2).followed.height
    for sensor in ('ouster', 'zed'):
        assert drawn - 0.07 < float(by_model['row_line'][f'{sensor}_crest_m']) < drawn + 0.01
        assert 0.0 < float(by_model['row_line'][f'{sensor}_crest_variation']) < 0.25


def test_eval_command_errors(tmp_path, slices):
    result = eval_command(slices['real']['path'], '--set', 'x_res=0.2')
    assert result.returncode == 2 and "'x_res' is not a detector parameter" in result.stderr
    result = eval_command(slices['real']['path'], '--set', 'x_min=3', '--set', 'x_max=2')
    assert result.returncode == 2 and 'x_min (3.0) must be less than x_max (2.0)' in result.stderr
    result = eval_command(tmp_path / 'nothing')
    assert result.returncode == 2 and 'does not exist' in result.stderr


def _quaternion_matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _decoded(folder: Path) -> dict[str, list]:
    """Every message of the bag's mcap file, decoded by the mcap reader Foxglove's tools use."""
    from mcap.reader import make_reader  # noqa: PLC0415
    from mcap_ros2.decoder import DecoderFactory  # noqa: PLC0415

    out: dict[str, list] = {}
    with open(folder / f'{folder.name}.mcap', 'rb') as stream:
        for _, channel, _, decoded in make_reader(stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            out.setdefault(channel.topic, []).append(decoded)
    return out


def test_results_bag_has_clouds_lines_markers_and_scores(slices, tmp_path):
    from windrow_centerline.io.bagread import open_reader  # noqa: PLC0415

    result = eval_command(slices['real']['path'], '--out', tmp_path / 'results.mcap')
    assert result.returncode == 0, result.stderr
    with open_reader(tmp_path / 'results') as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        markers = next(c for c in reader.connections if c.topic == '/windrow_centerline/markers')
        _, _, raw = next(iter(reader.messages(connections=[markers])))
        line, spheres = reader.deserialize(raw, markers.msgtype).markers
        assert (line.ns, len(line.points), spheres.ns, len(spheres.points)) == ('ouster/centerline', 6, 'ouster/points', 6)
        path = next(c for c in reader.connections if c.topic == '/windrow_centerline/ouster/centerline')
        _, _, raw = next(iter(reader.messages(connections=[path])))
        poses = reader.deserialize(raw, path.msgtype).poses
        # oriented along the line as the node's Path is: the windrow runs forward (+y), turned 90 degrees
        assert all(abs(p.pose.orientation.z - p.pose.orientation.w) < 0.1 for p in poses)
    assert counts['/ouster/points'] == 19 and counts['/windrow_centerline/zed/centerline'] == 24
    assert counts['/windrow_centerline/markers'] == 19 + 24
    assert counts['/windrow_centerline/agreement'] == 19
    assert counts['/tf_static'] == 1 and counts['/robot_description'] == 1
    again = eval_command(slices['real']['path'], '--out', tmp_path / 'results.mcap')
    assert again.returncode == 2 and 'exists already' in again.stderr


def test_results_bag_and_slice_open_in_the_viewers_readers(slices, tmp_path):
    # the mcap readers (as Foxglove reads a file) decode every message of the simulated slice and
    # of its results bag; /tf_static links each cloud's frame to base_link as the URDF does
    from windrow_centerline.io.urdf import load_urdf  # noqa: PLC0415
    from windrow_centerline.resources import DEFAULT_URDF, config_file  # noqa: PLC0415

    source = Path(slices['mcap']['path'])
    result = eval_command(source, '--out', tmp_path / 'results.mcap')
    assert result.returncode == 0, result.stderr
    tree = load_urdf(config_file(DEFAULT_URDF))
    for folder in (source, tmp_path / 'results'):
        messages = _decoded(folder)
        links = {t.child_frame_id: (t.header.frame_id, t.transform) for t in messages['/tf_static'][0].transforms}
        for cloud_topic, frame in (('/ouster/points', 'os_sensor'), ('/zed/zed_node/point_cloud/cloud_registered',
                                                                   'zed_left_camera_frame')):
            assert messages[cloud_topic][0].header.frame_id == frame
            chain, at = np.eye(4), frame
            while at != 'base_link':
                parent, transform = links[at]
                step = np.eye(4)
                step[:3, :3] = _quaternion_matrix(transform.rotation)
                step[:3, 3] = [transform.translation.x, transform.translation.y, transform.translation.z]
                chain, at = step @ chain, parent
            np.testing.assert_allclose(chain, tree.transform('base_link', frame).matrix(), atol=1e-9)
    truth_in, truth_out = (len(_decoded(f)['/ground_truth/centerline']) for f in (source, tmp_path / 'results'))
    assert truth_out == truth_in > 0  # the truth comes along
    assert len(messages['/windrow_centerline/markers']) == len(messages['/ouster/points']) + len(
        messages['/zed/zed_node/point_cloud/cloud_registered'])
