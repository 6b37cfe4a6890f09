"""The parameter table: settings validation, and the generated params file and README table."""

from __future__ import annotations

import dataclasses
from dataclasses import replace
import re

from hypothesis import example, given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
import yaml

from windrow_centerline import params, topics
from windrow_centerline.choices import PARAMETER_CHOICES, GroundModel
from windrow_centerline.errors import SettingsError
from windrow_centerline.settings import DetectorSettings, GuidanceSettings


def test_defaults_are_the_reference_nodes():
    s = DetectorSettings()
    assert (s.x_min, s.x_max, s.y_min, s.y_max) == (-2.0, 2.0, 4.0, 10.0)
    assert (s.x_grid_resolution, s.y_grid_resolution) == (0.4, 1.0)
    assert (s.height_threshold_percentile, s.min_points_per_cell, s.use_median) == (0.5, 3, False)
    assert (s.smoothing_window, s.ridge_keep_percent, s.forward_axis) == (5, 30.0, 'y')
    assert (s.lateral_cells, s.forward_cells) == (11, 7)  # floor(span / cell) + 1, as the reference


@pytest.mark.parametrize(('values', 'message'), [
    ({'x_min': 2.0}, r'x_min \(2.0\) must be less than x_max \(2.0\)'),
    ({'y_min': 11.0}, r'y_min \(11.0\) must be less than y_max'),
    ({'x_grid_resolution': 0.0}, 'x_grid_resolution must be >= 0.01'),
    ({'y_grid_resolution': -1.0}, 'y_grid_resolution must be >= 0.01'),
    ({'height_threshold_percentile': 1.5}, 'height_threshold_percentile must be <= 1.0'),
    ({'height_threshold_percentile': -0.1}, 'height_threshold_percentile must be >= 0.0'),
    ({'forward_axis': 'z'}, 'forward_axis must be one of y, x'),
    ({'min_points_per_cell': 2.5}, 'min_points_per_cell must be an integer'),
    ({'use_median': 1}, 'use_median must be a bool'),
    ({'x_max': float('nan')}, 'x_max must be finite'),
    ({'x_grid_resolution': 0.01, 'y_grid_resolution': 0.01, 'x_min': -100.0, 'x_max': 100.0},
     'grid of 20001 x 601 cells'),
])
def test_invalid_settings_name_the_parameter(values, message):
    with pytest.raises(SettingsError, match=message):
        DetectorSettings.from_values(values)


def test_stereo_sensors_get_the_stereo_ground_model():
    s = DetectorSettings()
    assert (s.for_sensor('ouster').ground_model, s.for_sensor('zed').ground_model) == ('row_line', 'lidar_rows')
    assert s.for_sensor('ouster') == s and s.for_sensor('zed') is s.for_sensor('zed')  # not rebuilt per cloud
    assert s.for_sensor('zed') == DetectorSettings(ground_model='lidar_rows', stereo=True,
                                                   cloud_filter=s.filter_of('zed'))
    assert not s.for_sensor('ouster').stereo and s.for_sensor('zed').stereo  # its rows' noise grows with range
    assert DetectorSettings(stereo=True).for_sensor('ouster') == s  # a LiDAR's settings again
    other = DetectorSettings(stereo_sensors=['front_stereo'], stereo_ground_model='none')
    assert other.for_sensor('zed').ground_model == 'row_line' and other.for_sensor('front_stereo').ground_model == 'none'
    paper = DetectorSettings.paper()
    assert paper.for_sensor('zed').ground_model == paper.for_sensor('ouster').ground_model == 'none'
    with pytest.raises(SettingsError, match='stereo_ground_model must be one of none, row_line, grid_slope, lidar_rows'):
        DetectorSettings(stereo_ground_model='plane')
    with pytest.raises(SettingsError, match='stereo_sensors must be a list of strings'):
        DetectorSettings.from_values({'stereo_sensors': 'zed'})


def test_topic_parameters():
    assert topics.sensor_topic_default('ouster') == '/ouster/points'
    assert topics.sensor_topic_default('zed') == '/zed/zed_node/point_cloud/cloud_registered'
    assert topics.sensor_topic_default('front') == '/front/points'
    with pytest.raises(SettingsError, match='ouster.input_topic must be a non-empty topic name'):
        params.check_parameter('ouster.input_topic', '')


def test_committed_params_file_is_generated_from_the_table(repo):
    committed = (repo / 'config' / 'windrow_centerline.yaml').read_text()
    assert committed == params.params_yaml(), 'run `make params` after changing windrow_centerline/params.py'
    paper = (repo / 'config' / 'windrow_centerline_paper.yaml').read_text()
    assert paper == params.params_yaml(params.PAPER_VALUES, sensor_values=params.PAPER_SENSOR_VALUES), \
        'run `make params`'


def test_params_file_loads_back_to_the_defaults(repo):
    loaded = yaml.safe_load((repo / 'config' / 'windrow_centerline.yaml').read_text())
    values = loaded[params.PARAMS_FILE_KEY]['ros__parameters']  # the node in any namespace
    for spec in params.PARAMETERS:
        if spec.group == params.REFERENCE_GROUP:
            assert spec.name not in values, spec.name  # set on the command line only
        else:
            assert values[spec.name] == spec.default, spec.name
    filters = {'filter_voxel': 0.3, 'filter_min_points': 4, 'filter_max_range': 12.0}
    assert values['ouster'] == {'input_topic': '/ouster/points', 'filter': False, **filters}  # off for a LiDAR
    assert values['zed']['filter'] is True


def test_settings_fields_are_generated_from_the_table(repo):
    committed = (repo / 'windrow_centerline' / 'settings_fields.py').read_text()
    assert committed == params.settings_fields_source(), 'run `make params` after changing parameters.yaml'


def test_a_stale_settings_file_is_seen(monkeypatch):
    # the check above must be able to fail: a default changed in the table changes the source
    before = params.settings_fields_source()
    spec = params.SPECS['min_ridge_height']
    changed = tuple(dataclasses.replace(s, default=0.2) if s is spec else s for s in params.PARAMETERS)
    monkeypatch.setattr(params, 'PARAMETERS', changed)
    after = params.settings_fields_source()
    assert after != before and 'min_ridge_height: float = 0.2' in after


def test_every_settings_field_is_typed_and_documented(repo):
    import ast  # noqa: PLC0415

    tree = ast.parse((repo / 'windrow_centerline' / 'settings_fields.py').read_text())
    for cls in (node for node in tree.body if isinstance(node, ast.ClassDef)):
        body = cls.body[1:]  # after the class docstring
        annotated = [i for i, node in enumerate(body) if isinstance(node, ast.AnnAssign)]
        assert annotated, cls.name
        for i in annotated:  # each field: a type, a default, then its docstring
            assert body[i].value is not None and isinstance(body[i + 1], ast.Expr), (cls.name, body[i].target.id)


def test_docs_parameter_table_is_current(repo):
    docs = (repo / 'docs' / 'parameters.md').read_text()
    assert params.markdown_table() in docs, 'run `make params`'


def test_every_description_is_one_short_sentence():
    # these texts are what `ros2 param describe` shows: what the parameter does, no measurements
    for spec in (*params.PARAMETERS, *params.SENSOR_PARAMETERS):
        text = spec.description
        assert len(text) <= params.DESCRIPTION_LIMIT, f'{spec.name}: {len(text)} characters'
        assert text.endswith('.') and not re.search(r'[.!?] [A-Z]', text), f'{spec.name}: not one sentence: {text}'
        assert spec.group in params.GROUPS, spec.name


def test_the_table_file_gives_the_settings_their_fields():
    from dataclasses import fields  # noqa: PLC0415

    detector = {f.name for f in fields(DetectorSettings)}
    guidance = {f.name for f in fields(GuidanceSettings)}
    # not parameters: the per sensor filters, and what for_sensor sets
    assert detector == {s.name for s in params.PARAMETERS if s.detector} | {'filters', 'stereo', 'cloud_filter'}
    assert not DetectorSettings.from_values({'stereo': True}).stereo  # not a parameter: values do not set it
    assert guidance == {s.name for s in params.PARAMETERS if s.guidance}
    assert {'stereo_sensors', 'row_sigma'} <= detector & guidance  # both need them
    assert DetectorSettings().stereo_sensors == ('zed',)  # a frozen tuple, not the table's list


def test_grid_figures_are_kept_per_settings_object_and_stay_out_of_its_identity():
    import pickle  # noqa: PLC0415

    settings = DetectorSettings(forward_axis='x', x_min=4.0, x_max=10.0, y_min=-2.0, y_max=2.0,
                                x_grid_resolution=1.0, y_grid_resolution=0.4)
    assert (settings.lateral_min, settings.forward_max, settings.lateral_cells, settings.forward_cells) == (-2.0, 10.0, 11, 7)
    np.testing.assert_allclose(settings.row_centres, 4.5 + np.arange(7))
    np.testing.assert_allclose(settings.lateral_centres, -1.8 + 0.4 * np.arange(11))
    with pytest.raises(ValueError):
        settings.row_centres[0] = 0.0  # shared by every cloud: read-only
    fresh = DetectorSettings(forward_axis='x', x_min=4.0, x_max=10.0, y_min=-2.0, y_max=2.0,
                             x_grid_resolution=1.0, y_grid_resolution=0.4)
    assert settings == fresh and hash(settings) == hash(fresh)
    copied = pickle.loads(pickle.dumps(settings))
    assert copied == settings and copied.forward_cells == 7
    # a replaced value is a new object with figures of its own
    assert replace(settings, x_max=12.0).forward_cells == 9


def test_the_per_sensor_filter_is_on_for_stereo_sensors_only_and_each_value_is_checked():
    s = DetectorSettings()
    zed = s.for_sensor('zed').cloud_filter
    assert s.for_sensor('ouster').cloud_filter is None and zed is not None  # off for LiDARs
    assert (zed.voxel, zed.min_points, zed.max_range) == (0.3, 4, 12.0)
    values = {'zed.filter': False, 'ouster.filter': True, 'ouster.filter_voxel': 0.3}
    given = DetectorSettings.from_values(values)
    assert given.for_sensor('zed').cloud_filter is None
    assert given.for_sensor('ouster').cloud_filter.voxel == 0.3
    assert given.for_sensor('zed').for_sensor('zed') is given.for_sensor('zed')  # not rebuilt per cloud
    assert DetectorSettings.paper().for_sensor('zed').cloud_filter is None  # its clouds came filtered
    with pytest.raises(SettingsError, match='zed.filter_voxel must be >= 0.01, got 0.0'):
        DetectorSettings.from_values({'zed.filter_voxel': 0.0})
    with pytest.raises(SettingsError, match='front.filter_min_points must be an integer'):
        params.check_parameter('front.filter_min_points', 2.5)
    assert params.sensor_spec('filter_voxel') is None  # only as <sensor>.filter_voxel


def test_the_params_files_give_each_sensor_its_filter(tmp_path):
    from windrow_centerline.cli_support.arguments import params_file_values, parse_value  # noqa: PLC0415

    text = params.params_yaml(sensors=['ouster', 'zed'])
    path = tmp_path / 'p.yaml'
    path.write_text(text.replace('      filter_voxel: 0.3\n', '      filter_voxel: 0.25\n', 1))
    values = params_file_values(path)
    assert values['ouster.filter'] is False and values['zed.filter'] is True
    assert values['ouster.filter_voxel'] == 0.25  # the first sensor's block was changed
    assert DetectorSettings.from_values(values).filter_of('ouster').voxel == 0.25
    assert parse_value('zed.filter', 'false') is False
    with pytest.raises(SettingsError, match='not a detector parameter'):
        parse_value('zed.nothing', '1')


# Every value of each parameter's type, whatever its range (the writer must keep it, the checks judge it).
_VALUES_OF_TYPE = {
    'double': st.floats(allow_nan=False, allow_infinity=False), 'integer': st.integers(-2**63, 2**63 - 1),
    'bool': st.booleans(), 'string': st.text(), 'string_array': st.lists(st.text(), max_size=4),
}
_WRITTEN = [spec for spec in params.PARAMETERS if spec.group != params.REFERENCE_GROUP and spec.name != 'sensors']


@settings(max_examples=200, deadline=None)
@given(values=st.fixed_dictionaries({spec.name: _VALUES_OF_TYPE[spec.type] for spec in _WRITTEN}),
       voxel=st.floats(allow_nan=False, allow_infinity=False))
@example(values={**params.defaults(), 'target_frame': 'on', 'odometry_topic': '1e3', 'urdf_file': 'y',
                 'stereo_sensors': ['null', '0x10', '1_000', "it's", 'a: b', '#c', '']}, voxel=1e300)
@example(values={**params.defaults(), 'target_frame': '\x85', 'odometry_topic': 'a\u2028b', 'urdf_file': '\t'},
         voxel=0.0)
def test_every_value_reads_back_from_the_params_file(values, voxel):
    text = params.params_yaml({k: v for k, v in values.items() if k != 'sensors'}, sensors=['ouster'],
                              sensor_values={'filter_voxel': voxel})
    loaded = yaml.safe_load(text)[params.PARAMS_FILE_KEY]['ros__parameters']
    for spec in _WRITTEN:
        assert loaded[spec.name] == values[spec.name], (spec.name, text)
        assert type(loaded[spec.name]) is type(values[spec.name]), spec.name
    assert loaded['ouster']['filter_voxel'] == voxel


def test_strings_a_reader_could_take_for_numbers_or_bools_are_quoted():
    # YAML 1.1 and ROS's params parser read a plain on / 1e3 as a bool / a double
    for text in ('on', 'Off', 'yes', 'n', 'true', 'null', '~', '1e3', '1_000', '.5', 'inf', 'NaN', '-2'):
        assert params.yaml_value(text) == f"'{text}'", text
    assert params.yaml_value('/ouster/points') == '/ouster/points'  # the rest plain, as a user writes it
    assert params.yaml_value(['ouster', 'zed']) == '[ouster, zed]'
    assert params.yaml_value(0.3) == '0.3' and params.yaml_value(False) == 'false'


def test_every_choice_parameter_is_named_by_its_enum():
    # the code's names of the choices and the table's are one list: a choice the code does not
    # know would pass the node's validation and then be taken for another
    with_choices = {spec.name: spec.choices for spec in params.PARAMETERS if spec.choices}
    assert {name: tuple(choice) for name, choice in PARAMETER_CHOICES.items()} == with_choices
    assert str(GroundModel.LIDAR_ROWS) == f'{GroundModel.LIDAR_ROWS}' == 'lidar_rows' == GroundModel.LIDAR_ROWS
