"""windrow_centerline_accuracy (cli/accuracy.py): held-out accuracy of settings on the simulated scenarios, as a user runs it."""

from __future__ import annotations

import json
from pathlib import Path
import re

import numpy as np
import pytest

from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.sensors import OusterModel, ZedModel

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_accuracy')


def test_accuracy_command_sets_the_irregularity(tmp_path, capsys):
    # seen perfectly, the irregular windrow's error is mostly its meander and section (seeds 0-1,
    # 3 frames: 0.97 cm); both off, what is left is the ground's roughness (0.31 cm)
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    common = ['--observation', 'perfect', '--scenarios', 'irregular_stress', '--seeds', '0', '1', '--frames', '3',
              '--candidates', 'default', '--cluster', 'none']
    rmse, lumps = {}, {}
    for label, extra in (('own', []), ('off', ['--meander', '0', '--section', '0'])):
        out = tmp_path / f'{label}.json'
        assert main([*common, *extra, '--json', str(out)]) == 0
        figures = json.loads(out.read_text())
        rmse[label] = figures['scenarios']['irregular_stress']['default']['ouster']['rmse']
        lumps[label] = figures['scenarios']['irregular_stress']['default']['ouster']['crest_variation']
    assert figures['irregularity'] == {'meander': 0.0, 'section': 0.0}
    printed = capsys.readouterr().out
    assert 'meander 0 m, section +-0 %' in printed
    assert rmse['off'] < 0.005 < 0.008 < rmse['own'], rmse
    # the crest read along the rows: +-25 % drawn (read 17.6 %); none drawn leaves the ground's
    # roughness under the crest (1.5 cm of about 0.35 m: read 2.2 %)
    assert lumps['off'] < 0.05 < 0.12 < lumps['own'] < 0.35, lumps
    zed_off = figures['scenarios']['irregular_stress']['default']['zed']['crest_variation']
    # the printed line carries the JSON's figures (the last run's: both off)
    assert re.search(rf"crest variation along the rows .*: irregular_stress {100 * lumps['off']:.1f} / {100 * zed_off:.1f}\n",
                     printed)
    assert main([*common, '--section', '0.5']) == 2
    assert 'section variation 0.5 is outside 0-0.35' in capsys.readouterr().err


def test_accuracy_command_scores_the_perfect_observation(tmp_path, capsys):
    # The command's --observation reaches every candidate: both columns see the same surface (the
    # stereo settings lent the LiDAR settings' ground on it), and the paper's lean is in its JSON.
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    out = tmp_path / 'perfect.json'
    assert main(['--observation', 'perfect', '--scenarios', 'slope', '--seeds', '2', '--frames', '3',
                 '--seconds', '3', '--cluster', 'none', '--bands', '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'seen by the true surface' in printed and printed.count('8-10 m') == 6  # each candidate's bands
    figures = json.loads(out.read_text())
    assert figures['observation'] == 'perfect'
    slope = figures['scenarios']['slope']
    assert slope['paper']['ouster']['rmse'] > 0.05 and slope['default']['ouster']['rmse'] < 0.015
    # the paper's lean puts rows over the 6 cm bound, the defaults' none
    assert slope['paper']['ouster']['over_bound'] > 0 and slope['default']['ouster']['over_bound'] == 0
    assert slope['default']['zed']['rmse'] == pytest.approx(slope['default']['ouster']['rmse'], abs=0.002)
    # the verdict against the targets follows the figures: the paper's lean misses both on the slope
    paper_verdict, default_verdict = figures['targets']['paper']['ouster'], figures['targets']['default']['ouster']
    assert paper_verdict['rmse_missed'] == {'slope': pytest.approx(slope['paper']['ouster']['rmse'])}
    assert paper_verdict['max_missed'] == {'slope': slope['paper']['ouster']['bound_band']['over_bound']}  # 4-8 m
    assert default_verdict['rmse_met'] == default_verdict['p99_met'] == default_verdict['max_met'] == ['slope']
    assert figures['targets']['default']['zed']['rmse_bound'] == pytest.approx(0.03)
    assert figures['targets']['default']['zed']['p99_bound'] == pytest.approx(0.05)
    assert re.search(r'\n  paper +ouster RMSE 0 \(slope \d+\.\d\d cm\) p99 0 \(slope \d+\.\d cm\) '
                     r'max 0 \(slope \d+ points\)', printed)
    assert re.search(r'\n  default +ouster RMSE 1 p99 1 max 1; zed RMSE 1 p99 1 max 1\n', printed)
    # every row point lies in one of the three bands (4-10 m), and the defaults hold in each
    bands = slope['default']['ouster']['bands']
    assert sum(band['points'] for band in bands.values()) == slope['default']['ouster']['points']
    assert all(band['points'] > 0 and band['rmse'] < 0.015 for band in bands.values())


@pytest.mark.slow  # scenes rendered with and without depth noise
def test_exact_depth_takes_only_the_stereo_depth_noise_away(monkeypatch, tmp_path, capsys):
    # --observation exact_depth renders the ZED without its disparity error and changes nothing
    # else: the Ouster's model and the ZED's others are those of the sensors observation.
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415
    from windrow_centerline.evaluation import settings_accuracy as accuracy  # noqa: PLC0415

    given = {}

    class Recording(accuracy.Renderer):
        def __init__(self, scenario, models, tree=None):
            given[len(given)] = dict(models)
            super().__init__(scenario, models, tree)

    monkeypatch.setattr(accuracy, 'Renderer', Recording)
    scenario = build('straight', 2.0, seed=2)
    (sensors,) = accuracy.scenario_errors(scenario, [accuracy.IMPROVED], [1.0], seed=2)
    (exact,) = accuracy.scenario_errors(scenario, [accuracy.IMPROVED], [1.0], seed=2, observation='exact_depth')
    assert given[0]['ouster'] == given[1]['ouster'] == OusterModel()
    assert given[0]['zed'] == ZedModel() and given[0]['zed'].disparity_noise_px > 0
    assert given[1]['zed'] == ZedModel(disparity_noise_px=0.0)
    assert exact['zed']['rmse'] != sensors['zed']['rmse']
    out = tmp_path / 'exact.json'
    assert main(['--observation', 'exact_depth', '--scenarios', 'straight', '--seeds', '2', '--frames', '2',
                 '--seconds', '2', '--candidates', 'default', '--cluster', 'none', '--json', str(out)]) == 0
    assert 'seen by the sensors (the ZED without depth noise)' in capsys.readouterr().out
    assert json.loads(out.read_text())['observation'] == 'exact_depth'


def test_accuracy_command_pools_the_scenario_set(tmp_path, capsys):
    # The targets are set on the scenario set: besides each scenario, its frames as one sample.
    # Its RMSE is the scenarios' pooled by their points (not the mean of their RMSEs), its points
    # over 6 cm their sum; the paper's lean on the slope weighs in by its own points only.
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    out = tmp_path / 'set.json'
    assert main(['--observation', 'perfect', '--scenarios', 'straight', 'slope', '--seeds', '2', '--frames', '2',
                 '--seconds', '2', '--cluster', 'none', '--candidates', 'paper', 'default', '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    for label in ('paper', 'default'):
        for sensor in ('ouster', 'zed'):
            parts = [figures['scenarios'][name][label][sensor] for name in ('straight', 'slope')]
            whole = figures['set'][label][sensor]
            assert whole['points'] == sum(p['points'] for p in parts) > 0
            assert whole['over_bound'] == sum(p['over_bound'] for p in parts)
            assert whole['bound_band']['over_bound'] == sum(p['bound_band']['over_bound'] for p in parts)
            assert whole['rmse'] == pytest.approx(np.sqrt(sum(p['points'] * p['rmse'] ** 2 for p in parts)
                                                          / whole['points']))
            assert whole['max'] == pytest.approx(max(p['max'] for p in parts))
    paper = figures['set']['paper']['ouster']
    assert re.search(r'\nall 2 +paper ', printed)
    near = paper['bound_band']  # the points 4-8 m ahead, where the 6 cm bound holds
    assert (f"  paper      ouster {100 * paper['rmse']:.2f} cm, {near['over_bound']} of {near['points']} "
            f"({100 * near['over_bound'] / near['points']:.2f} %)") in printed


@pytest.mark.slow  # renders several drives
def test_accuracy_command_scores_your_own_settings(tmp_path, capsys):
    # The paper's params file scored as 'yours' next to the built-in paper candidate: the same
    # frames and settings, so the same figures (and far from the defaults' on the 6 % slope).
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    paper_file = Path(__file__).resolve().parents[2] / 'config' / 'windrow_centerline_paper.yaml'
    out = tmp_path / 'yours.json'
    quick = ['--scenarios', 'slope', '--seeds', '2', '--frames', '2', '--seconds', '2', '--cluster', 'none']
    assert main([*quick, '--candidates', 'paper', 'default', '--params', str(paper_file), '--json', str(out)]) == 0
    figures = json.loads(out.read_text())
    assert list(figures['settings']) == ['paper', 'default', 'yours']
    assert figures['settings']['default'] == {} and figures['settings']['yours']['centerline_fit'] == 'moving_average'
    slope = figures['scenarios']['slope']
    assert slope['yours'] == slope['paper']
    assert slope['paper']['ouster']['rmse'] > 3 * slope['default']['ouster']['rmse']
    # a sweep: one candidate per combination, named by its values; --set applies to all of them
    assert main([*quick, '--candidates', 'none', '--set', 'ground_model=none',
                 '--sweep', 'centerline_fit=moving_average,line',
                 '--json', str(out)]) == 0
    figures = json.loads(out.read_text())
    assert list(figures['settings']) == ['centerline_fit=moving_average', 'centerline_fit=line']
    assert figures['settings']['centerline_fit=line'] == {'centerline_fit': 'line', 'ground_model': 'none'}
    # your settings equal to the defaults: no difference to them, over any draw of the seeds
    capsys.readouterr()
    two_seeds = ['--scenarios', 'slope', '--seeds', '2', '3', '--frames', '2', '--seconds', '2', '--cluster', 'none']
    assert main([*two_seeds, '--candidates', 'paper', 'default', '--set', 'fit_residual_sigma=0.005',
                 '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert figures['against_default']['yours']['ouster']['slope'] == {'difference': 0.0, 'spread': [0.0, 0.0]}
    paper = figures['against_default']['paper']['zed']['slope']
    slope = figures['scenarios']['slope']
    assert paper['difference'] == pytest.approx(slope['paper']['zed']['rmse'] - slope['default']['zed']['rmse'])
    assert 0 < paper['spread'][0] <= paper['difference'] <= paper['spread'][1]
    assert re.search(r'\n  yours +ouster slope \+0\.00 \[\+0\.00, \+0\.00\]; zed slope \+0\.00', printed)
    low, high = slope['paper']['ouster']['rmse_spread']
    assert low <= slope['paper']['ouster']['rmse'] <= high
    assert f"ouster RMSE 0 (slope {100 * slope['paper']['ouster']['rmse']:.2f} cm [{100 * low:.2f}, " in printed
    assert main([*quick, '--candidates', 'none']) == 2
    assert 'nothing to score' in capsys.readouterr().err
    assert main([*quick, '--candidates', 'best']) == 2
    assert 'unknown candidate best' in capsys.readouterr().err
    assert main([*quick, '--set', 'x_grid_resolution=-1']) == 2
    assert 'x_grid_resolution must be >=' in capsys.readouterr().err


@pytest.mark.slow
def test_accuracy_and_guidance_on_a_dask_cluster_give_the_same_figures(tmp_path):
    pytest.importorskip('distributed', reason='Dask is not installed (requirements.txt pins it)')
    from windrow_centerline.cli.accuracy import main as accuracy  # noqa: PLC0415
    from windrow_centerline.cli.guidance_report import main as guidance  # noqa: PLC0415

    for tool, args in ((accuracy, ['--scenarios', 'slope', 'curve', '--seeds', '2', '--frames', '2', '--seconds', '2',
                                   '--candidates', 'default']),
                       (guidance, ['--scenarios', 'straight', '--seconds', '2', '--empty-metres', '0'])):
        figures = {}
        for cluster in ('none', 'local:2'):
            out = tmp_path / f'{cluster.replace(":", "_")}.json'
            assert tool([*args, '--cluster', cluster, '--json', str(out)]) == 0
            figures[cluster] = out.read_text()
        assert figures['none'] == figures['local:2']


def test_accuracy_reports_the_stress_windrow_without_a_target(tmp_path, capsys):
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    out = tmp_path / 'stress.json'
    assert main(['--observation', 'perfect', '--scenarios', 'straight', 'slope', 'irregular_stress', '--seeds', '2',
                 '--frames', '2', '--seconds', '2', '--cluster', 'none', '--candidates', 'default',
                 '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert 'irregular_stress' in figures['scenarios']  # scored and printed
    verdict = figures['targets']['default']['zed']
    assert verdict['scenarios'] == 2 and 'irregular_stress' not in verdict['rmse_met'] + list(verdict['rmse_missed'])
    assert 'scenarios met of 2 (irregular_stress: reported, no target)' in printed
    set_points = figures['set']['default']['ouster']['points']  # the set is the scenarios with a target
    assert set_points == sum(figures['scenarios'][n]['default']['ouster']['points'] for n in ('straight', 'slope'))
    assert re.search(r'\nall 2 +default ', printed) and 'ZED RMSE / Ouster RMSE' in printed
