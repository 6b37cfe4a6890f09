"""The command lines' arguments (cli/arguments.py): values parsed by the parameter table, params files read back."""

from __future__ import annotations

from pathlib import Path

import pytest

from windrow_centerline.cli_support.arguments import params_file_values, parse_value, sweep_combinations, values_from
from windrow_centerline.errors import SettingsError
from windrow_centerline.settings import DetectorSettings


def test_parse_value_types():
    assert parse_value('use_median', 'true') is True
    assert parse_value('min_points_per_cell', '7') == 7
    with pytest.raises(SettingsError, match='takes a double'):
        parse_value('x_min', 'left')
    # a string array's items are joined by + (a sweep's values are split at commas)
    assert parse_value('stereo_sensors', 'zed+zed_rear') == ['zed', 'zed_rear']
    assert parse_value('stereo_sensors', '') == []
    assert DetectorSettings.from_values({'stereo_sensors': parse_value('stereo_sensors', 'a+b')}).stereo_sensors \
        == ('a', 'b')


def test_settings_from_the_command_line(tmp_path):
    # --params, then each --set on top; a sweep's combinations on top of that, each checked whole
    paper = Path(__file__).resolve().parents[2] / 'config' / 'windrow_centerline_paper.yaml'
    values = values_from(paper, ['min_points_per_cell=3'])
    assert values['centerline_fit'] == 'moving_average' and values['min_points_per_cell'] == 3
    swept, combos = sweep_combinations(values, ['x_grid_resolution=0.2,0.4', 'use_median=true,false'])
    assert swept == ['x_grid_resolution', 'use_median'] and len(combos) == 4
    assert all(c['centerline_fit'] == 'moving_average' and c['min_points_per_cell'] == 3 for c in combos)
    assert {(c['x_grid_resolution'], c['use_median']) for c in combos} == {(0.2, True), (0.2, False),
                                                                           (0.4, True), (0.4, False)}
    assert sweep_combinations({}, []) == ([], [{}])
    with pytest.raises(SettingsError, match="--set takes NAME=VALUE, got 'x_min'"):
        values_from(None, ['x_min'])
    with pytest.raises(SettingsError, match='--sweep takes NAME=V1,V2'):
        sweep_combinations({}, ['=1,2'])
    with pytest.raises(SettingsError, match=r'x_min \(3.0\) must be less than x_max \(2.0\)'):
        sweep_combinations({'x_max': 2.0}, ['x_min=1,3'])
    with pytest.raises(SettingsError, match='cannot read params file'):
        values_from(tmp_path / 'missing.yaml', [])
    listed = tmp_path / 'list.yaml'
    listed.write_text('- x_min: 1.0\n')
    with pytest.raises(SettingsError, match='is not a params file: its top level is a list'):
        values_from(listed, [])


@pytest.mark.parametrize('key', ['/**/windrow_centerline', 'windrow_centerline_centroid_node',
                                 '/ouster/windrow_centerline_centroid_node', '/**'])
def test_params_files_of_this_node_in_any_namespace_and_of_the_reference_node(tmp_path, key):
    path = tmp_path / 'params.yaml'
    path.write_text(f'{key}:\n  ros__parameters:\n    y_max: 9.0\n    input_topic: /ouster/points\n')
    assert params_file_values(path) == {'y_max': 9.0}  # the detector's values only
