"""Generated slices replayed through the running node: the guidance it publishes against the
ground truth - a windrow that ends, one with gaps, a curve with the ZED switched off halfway,
a neighbouring windrow on a wide grid."""

from __future__ import annotations

from pathlib import Path
import time

import numpy as np
import pytest

from windrow_centerline import topics
from windrow_centerline.evaluation import guidance_truth as guidance_eval
from windrow_centerline.evaluation.hil import unaccounted_drops
from windrow_centerline.io.bagread import open_reader, read_paths
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.ros.dds import loopback_environment
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.slices import SliceOptions, write_scenario_slice
from windrow_centerline.sim.truth import lateral_at

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_guidance_node')

LOOKAHEAD = 6.0
ZED_OFF = 2.0
RUNS = {  # name: (scenario, seconds, seed, slice options, node parameters)
    'end': ('end', 4.0, 5, {}, []),
    'gaps': ('gaps', 3.0, 6, {}, []),
    'curve': ('curve', 4.0, 7, {'sensor_off': (('zed', ZED_OFF),)}, []),
    'neighbour': ('two-windrows', 3.0, 8, {}, ['-p', 'x_min:=-6.0', '-p', 'x_max:=6.0']),
}


@pytest.fixture(scope='module')
def runs(ros, tmp_path_factory):
    """Each slice written and replayed once through its own node; the recorder's results."""
    from windrow_centerline.ros_tools.bag_replay import ReplayOptions, run_hil, sensor_topics  # noqa: PLC0415
    from windrow_centerline.ros_tools.node_harness import NodeProcess  # noqa: PLC0415

    out = {}
    for name, (scenario_name, seconds, seed, options, node_args) in RUNS.items():
        folder = tmp_path_factory.mktemp(name)
        scenario = build(scenario_name, seconds, seed)
        summary = write_scenario_slice(folder / 'slice', scenario, seed, 'mcap',
                                       options=SliceOptions(ouster_columns=512, **options))
        args = ['-p', f'urdf_file:={config_file(DEFAULT_URDF)}', '-p', 'diagnostics_period:=0.2', *node_args]
        with NodeProcess(args, env=loopback_environment(), log_dir=folder) as process:
            time.sleep(1.5)  # the replay's warm-up then waits until the node answers
            assert process.running(), process.log()
            report, recorder = run_hil(Path(summary['path']), ReplayOptions(rate=1.0, warmup=0.5, progress=False),
                                       sensor_topics([]))
            recorder.close()
            assert 'Traceback' not in process.log()
        with open_reader(Path(summary['path'])) as reader:
            truth = read_paths(reader, topics.TRUTH)
        answered = sorted(s for t in recorder.times.values() for s in t.answered)
        out[name] = {'scenario': scenario, 'report': report, 'recorder': recorder, 'truth': truth,
                     'answered': answered, 'start': min(truth)}
    return out


def lookahead_errors(run, since: float = -np.inf, until: float = np.inf) -> np.ndarray:
    """Guidance lateral minus the truth at the look-ahead, per answered cloud in the window."""
    window = [s for s in run['answered'] if run['start'] + since <= s < run['start'] + until]
    lateral = {s: g[0] for s, g in run['recorder'].guidance.items()}
    return guidance_eval.lookahead_errors(lateral, run['truth'], LOOKAHEAD, window)


def in_grid(truth: np.ndarray) -> bool:
    return guidance_eval.windrow_in_grid(truth, DetectorSettings())


def rmse(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def test_every_cloud_answered_or_counted_lost(runs):
    # every cloud the replay sent is answered, or was lost on the way and counted so by the node
    # (a machine busy enough drops clouds at 1x: the keep-last queue overflows; the node must say so)
    for name, run in runs.items():
        assert not unaccounted_drops(run['report']), (name, run['report'])
        assert all(row['frames_out'] > 0 for row in run['report'].values()), run['report']


def test_windrow_end_is_lost_within_two_metres_and_guidance_stops(runs):
    run = runs['end']
    guidance, truth = run['recorder'].guidance, run['truth']
    stamps = run['answered']
    seen = [s for s in stamps if in_grid(truth[s])]
    assert len(seen) > 40 and not in_grid(truth[stamps[-1]])
    # while the windrow is in the grid and its end not yet near: guidance on every cloud after the first few
    steady = [s for s in seen if s - stamps[0] > 0.3 and s < seen[-1] - 1.0]
    assert all(s in guidance for s in steady)
    assert rmse(lookahead_errors(run, 0.3, seen[-1] - stamps[0] - 1.0)) <= 0.03
    # the hay leaves the grid's near edge: guidance stops within 2 m of travel after that
    speed = run['scenario'].drive.speed
    after = [s for s in stamps if s > seen[-1]]
    last_guidance = max(s for s in stamps if s in guidance)
    assert (last_guidance - seen[-1]) * speed <= 2.0
    assert all(s not in guidance for s in after if (s - seen[-1]) * speed > 2.0)
    assert run['recorder'].states[-1] == 'lost'
    assert run['recorder'].guidance_diagnostics['state'] == 'lost'


def test_gaps_do_not_lose_the_windrow(runs):
    run = runs['gaps']
    stamps = [s for s in run['answered'] if s - run['start'] > 0.3]
    held = np.mean([s in run['recorder'].guidance for s in stamps])
    assert held >= 0.95, held  # 2-3 m gaps: the 6 m grid always holds hay beyond them
    assert rmse(lookahead_errors(run, 0.3)) <= 0.03


def test_curve_tracked_within_three_centimetres_and_zed_dropout(runs):
    run = runs['curve']
    before, after = lookahead_errors(run, 0.3, ZED_OFF), lookahead_errors(run, ZED_OFF + 0.5)
    assert len(before) > 40 and len(after) > 20
    assert rmse(before) <= 0.03 and rmse(after) <= 0.03, (rmse(before), rmse(after))
    # after the ZED stops, the fused line is the Ouster's alone: within its accuracy
    recorder, truth = run['recorder'], run['truth']
    fused_error, ouster_error = [], []
    for stamp, line in recorder.times['ouster'].lines.items():
        if stamp - run['start'] > ZED_OFF + 0.5 and stamp in recorder.fused and len(recorder.fused[stamp]):
            fused = recorder.fused[stamp]
            fused_error.append(fused[:, 0] - lateral_at(truth[stamp], fused[:, 1]))
            ouster_error.append(line[:, 0] - lateral_at(truth[stamp], line[:, 1]))
    fused_rmse = rmse(np.concatenate(fused_error)[np.isfinite(np.concatenate(fused_error))])
    ouster_rmse = rmse(np.concatenate(ouster_error)[np.isfinite(np.concatenate(ouster_error))])
    assert len(fused_error) > 20 and fused_rmse <= ouster_rmse + 0.005, (fused_rmse, ouster_rmse)
    assert recorder.guidance_diagnostics['fused_sensors'] == 'ouster'
    assert 'stale_zed' in recorder.guidance_diagnostics
    # never lost while the Ouster alone sends; lost once the replay is over and nothing sends
    assert all(s in recorder.guidance for s in recorder.times['ouster'].answered if s - run['start'] > 0.3)
    assert recorder.states[-1] == 'lost' and 'no sensor is sending' in recorder.guidance_diagnostics['reason']


def test_neighbouring_windrow_is_seen_and_not_followed(runs):
    run = runs['neighbour']
    errors = lookahead_errors(run, 0.3)
    assert len(errors) > 40
    assert np.max(np.abs(errors)) < 0.1, (np.round(errors, 3), run['recorder'].states)  # never on the neighbour
    assert rmse(errors) <= 0.03
    neighbour = float(run['recorder'].guidance_diagnostics['neighbour_lateral_m'])
    assert -3.5 - 0.3 < neighbour < -3.5 + 0.3  # reported where it lies (the tractor wanders +-0.1 m)
