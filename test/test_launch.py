"""The launch files and the RViz view, checked without the launch package (no wheel of it exists):
they import only launch and launch_ros, name executables and parameters that exist, install, and
the view shows topics the node and the drivers publish."""

from __future__ import annotations

import ast
from pathlib import Path
import re

import pytest
import yaml

from windrow_centerline import params, topics

REPO = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted((REPO / 'launch').glob('*.launch.py'))


def entry_points() -> set[str]:
    return set(re.findall(r"'(windrow_centerline_\w+) = ", (REPO / 'setup.py').read_text()))


def calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, 'id', None) == name]


def keyword(call: ast.Call, name: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


def test_there_are_the_launch_files():
    assert [p.name for p in LAUNCH_FILES] == ['windrow_centerline.launch.py', 'windrow_centerline_replay.launch.py']
    assert (REPO / 'launch' / 'windrow_centerline.launch.xml').is_file()


def test_the_xml_launch_file_starts_the_node_as_the_python_one_does():
    import xml.etree.ElementTree as ET  # noqa: PLC0415

    root = ET.parse(REPO / 'launch' / 'windrow_centerline.launch.xml').getroot()
    (node,) = root.findall('node')
    assert (node.get('pkg'), node.get('exec'), node.get('name')) == (
        'windrow_centerline', 'windrow_centerline_node', 'windrow_centerline')
    assert node.get('exec') in entry_points() and node.get('on_exit') == 'shutdown'
    assert {p.get('name') for p in node.findall('param') if p.get('name')} <= set(params.SPECS)
    assert {a.get('name') for a in root.findall('arg')} == {'params_file', 'urdf_file', 'robot_description', 'cmd_vel'}
    assert {e.get('name') for e in root.findall('set_env')} == {'FASTRTPS_DEFAULT_PROFILES_FILE', 'OPENBLAS_NUM_THREADS'}


@pytest.mark.parametrize('path', LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_imports_only_launch_and_names_what_exists(path):
    tree = ast.parse(path.read_text())
    imported = {n.module.split('.')[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name.split('.')[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert imported <= {'launch', 'launch_ros'}, imported
    assert any(isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description' for n in tree.body)
    constants = {n.targets[0].id: n.value.value for n in tree.body
                 if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant)}

    def value(expr: ast.expr) -> object:
        return constants[expr.id] if isinstance(expr, ast.Name) else ast.literal_eval(expr)

    ours = [c for c in calls(tree, 'Node') if value(keyword(c, 'package')) == 'windrow_centerline']
    assert ours, 'no node of this package'
    for node in ours:
        assert value(keyword(node, 'executable')) in entry_points()
        for item in ast.walk(keyword(node, 'parameters')):
            if isinstance(item, ast.Dict):
                for key in item.keys:
                    assert ast.literal_eval(key) in params.SPECS, ast.literal_eval(key)
    named = [s.value for s in ast.walk(tree) if isinstance(s, ast.Constant) and isinstance(s.value, str)]
    for executable in (s for s in named if s.startswith('windrow_centerline_') and ' ' not in s):
        assert executable in entry_points(), executable
    for config in ('windrow_centerline.yaml', 'fastdds_large_clouds.xml', 'windrow_centerline.rviz'):
        if config in named:
            assert (REPO / 'config' / config).is_file()


def test_setup_installs_the_launch_files():
    assert "('share/' + package_name + '/launch', glob('launch/*.launch.py') + glob('launch/*.launch.xml'))" in \
        (REPO / 'setup.py').read_text()


def test_the_rviz_view_shows_our_topics():
    view = yaml.safe_load((REPO / 'config' / 'windrow_centerline.rviz').read_text())
    manager = view['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'base_link'
    shown = {d['Topic']['Value'] for d in manager['Displays'] if 'Topic' in d}
    node_topics = {topics.of_node(t) for t in (topics.centerline('ouster'), topics.centerline('zed'), topics.FUSED,
                                               topics.TRACKED, topics.MARKERS, topics.GUIDANCE)}
    assert shown == node_topics | set(topics.DEFAULT_SENSOR_TOPICS.values())


def test_the_foxglove_layout_shows_our_topics():
    import json  # noqa: PLC0415

    layout = json.loads((REPO / 'config' / 'windrow_centerline.foxglove.json').read_text())
    panels = layout['configById']
    assert {panel.split('!')[0] for panel in panels} == {'3D', 'Plot'}
    known = {topics.of_node(t) for t in (topics.centerline('ouster'), topics.centerline('zed'), topics.FUSED,
                                         topics.TRACKED, topics.MARKERS, topics.GUIDANCE, topics.LATERAL_ERROR,
                                         topics.AGREEMENT)} | set(topics.DEFAULT_SENSOR_TOPICS.values()) | {topics.TRUTH}
    shown = set(panels['3D!windrow']['topics'])
    plotted = {path['value'].split('.')[0] for name, panel in panels.items() if name.startswith('Plot')
               for path in panel['paths']}
    assert shown | plotted <= known, (shown | plotted) - known
    assert topics.of_node(topics.AGREEMENT) in plotted and topics.of_node(topics.LATERAL_ERROR) in plotted
    placed = json.dumps(layout['layout'])
    assert all(name in placed for name in panels)  # every panel is on the page
