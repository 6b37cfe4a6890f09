"""NodeParameters: declared from the table, a change validated as a whole without side effects and
applied as one frozen NodeSettings, Humble's deferred way included (a fake node: no DDS)."""

from __future__ import annotations

from fake_node import FakeNode
import pytest
from rclpy.parameter import Parameter

from windrow_centerline import params
from windrow_centerline.errors import StartupError
from windrow_centerline.ros import compat
from windrow_centerline.ros.node_parameters import NodeParameters, NodeSettings, descriptor, sensor_names


def listening(node: FakeNode, refused: str | None = None) -> tuple[NodeParameters, list]:
    """Parameters of ``node`` handing each applied set to the returned list (``refused``: the node's own veto)."""
    parameters, applied = NodeParameters(node), []
    parameters.listen(lambda settings, changes: applied.append((settings, [c.name for c in changes])),
                      lambda changes: refused)
    return parameters, applied


def test_every_parameter_of_the_table_is_declared_with_its_range_and_choices():
    node = FakeNode()
    parameters = NodeParameters(node)
    names = {spec.name for spec in params.PARAMETERS}
    per_sensor = {f'{s}.{spec.name}' for s in parameters.sensor_names for spec in params.SENSOR_PARAMETERS}
    inputs = {params.sensor_topic_param(s) for s in parameters.sensor_names}
    assert set(node.parameters) == names | per_sensor | inputs
    follow = node.descriptors['follow']
    assert follow.additional_constraints == 'one of nearest, left, right'
    lookahead = descriptor(params.SPECS['lookahead_distance'])
    assert lookahead.floating_point_range[0].from_value == params.SPECS['lookahead_distance'].minimum
    assert parameters.settings == NodeSettings.from_values(parameters.values)


def test_an_invalid_start_names_the_parameter():
    with pytest.raises(StartupError, match='invalid parameter: .*follow'):
        NodeParameters(FakeNode({'follow': 'sideways'}))


def test_a_stereo_sensor_gets_the_stereo_defaults():
    node = FakeNode({'sensors': ['ouster', 'zed'], 'stereo_sensors': ['zed']})
    NodeParameters(node)
    spec = params.SENSOR_SPECS['filter']
    assert node.parameters['zed.filter'].value == params.sensor_default(spec, True)
    assert node.parameters['ouster.filter'].value == params.sensor_default(spec, False)


def test_a_rejected_change_changes_nothing_an_accepted_one_is_applied_once_as_a_whole(monkeypatch):
    monkeypatch.delenv(compat.SIMULATE_HUMBLE, raising=False)
    node = FakeNode()
    parameters, applied = listening(node)
    before = parameters.settings
    result = node.set_parameters_atomically([Parameter('lookahead_distance', value=5.0),
                                             Parameter('follow', value='sideways')])
    assert not result.successful and 'follow' in result.reason
    assert parameters.settings is before and node.parameters['lookahead_distance'].value != 5.0 and not applied
    assert node.set_parameters_atomically([Parameter('lookahead_distance', value=5.0),
                                           Parameter('follow', value='left')]).successful
    assert applied == [(parameters.settings, ['lookahead_distance', 'follow'])]
    assert parameters.settings.guidance.lookahead_distance == 5.0 and parameters.settings.guidance.follow == 'left'


def test_the_node_may_refuse_a_valid_change():
    node = FakeNode()
    parameters, applied = listening(node, refused='the steering is engaged')
    result = node.set_parameters_atomically([Parameter('lookahead_distance', value=5.0)])
    assert (result.successful, result.reason) == (False, 'the steering is engaged') and not applied


def test_on_humble_an_accepted_change_waits_for_apply_pending(monkeypatch):
    monkeypatch.setenv(compat.SIMULATE_HUMBLE, '1')
    node = FakeNode()
    parameters, applied = listening(node)
    assert not node.post_set and 'no post-set parameter callbacks' in node.logger.said('info')[0]
    assert node.set_parameters_atomically([Parameter('lookahead_distance', value=5.0)]).successful
    assert not applied
    parameters.apply_pending()
    parameters.apply_pending()  # nothing new: nothing applied twice
    assert [names for _, names in applied] == [['lookahead_distance']]


def test_sensor_names_the_reference_way_and_refused_lists():
    assert sensor_names(['ouster', 'zed'], '', '/') == ['ouster', 'zed']
    assert sensor_names(['ouster', 'zed'], '/zed/zed_node/point_cloud/cloud_registered', '/zed') == ['zed']
    for wrong in ([], ['ouster', 'ouster']):
        with pytest.raises(StartupError, match='non-empty list of distinct names'):
            sensor_names(wrong, '', '/')
