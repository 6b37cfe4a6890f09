"""The package's layers: each imports only the layers it stands on, the node none of the offline
tools, and the core needs no ROS."""

from __future__ import annotations

import ast
from pathlib import Path
import subprocess
import sys

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'windrow_centerline'
# Each layer and the layers it may import besides its own (docs/architecture.md). The node (ros)
# stands on the core alone: nothing of the simulator, the evaluation or the tools runs on the tractor.
CORE_LAYERS = ('foundation', 'io', 'detection', 'guidance')
MAY_IMPORT = {
    'foundation': (),
    'io': ('foundation',),
    'detection': ('foundation', 'io'),
    'guidance': ('foundation', 'io', 'detection'),
    'sim': ('foundation', 'io'),
    'evaluation': (*CORE_LAYERS, 'sim'),
    'ros': CORE_LAYERS,
    'ros_tools': (*CORE_LAYERS, 'sim', 'evaluation', 'ros'),
    'cli_support': (*CORE_LAYERS, 'sim', 'evaluation', 'ros'),
    'cli': (*CORE_LAYERS, 'sim', 'evaluation', 'ros', 'ros_tools', 'cli_support'),
}
LAYERS = tuple(MAY_IMPORT)
SUBPACKAGES = set(LAYERS[1:])


def layer_of(module: str) -> str:
    """The layer of a dotted module name inside the package (its first part after the package)."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 and parts[1] in SUBPACKAGES else 'foundation'


def imports_of(path: Path) -> set[str]:
    """Every module of the package that ``path`` imports, at the top or inside a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith('windrow_centerline')}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith('windrow_centerline'):
            found |= {f'{node.module}.{alias.name}' if node.module == 'windrow_centerline' else node.module
                      for alias in node.names}
    return found


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def allowed(importer: str, imported: str) -> bool:
    mine, theirs = layer_of(importer), layer_of(imported)
    return theirs == mine or theirs in MAY_IMPORT[mine]


def test_every_import_goes_to_a_layer_it_may_import():
    wrong = [f'{module_name(path)} imports {imported}' for path in sorted(PACKAGE.rglob('*.py'))
             for imported in sorted(imports_of(path)) if not allowed(module_name(path), imported)]
    assert not wrong, '\n'.join(wrong)


def test_every_module_name_is_unique_in_the_package():
    # one name, one thing: a module is found by its name alone (a package's folder counts as one)
    names: dict[str, list[str]] = {}
    for path in sorted(PACKAGE.rglob('*')):
        if path.name == '__init__.py' or '__pycache__' in path.parts or not (path.suffix == '.py' or path.is_dir()):
            continue
        names.setdefault(path.stem, []).append(str(path.relative_to(PACKAGE)))
    assert {name: where for name, where in names.items() if len(where) > 1} == {}


def test_the_layer_check_sees_a_wrong_import(tmp_path):
    # the check above must be able to fail: a detection module importing the ROS glue is caught,
    # and so is the node importing the simulator (as its warm-up once did)
    fake = tmp_path / 'bad.py'
    fake.write_text('def f():\n    from windrow_centerline.ros.node import WindrowCenterlineNode\n')
    assert imports_of(fake) == {'windrow_centerline.ros.node'}
    assert not allowed('windrow_centerline.detection.grid', 'windrow_centerline.ros.node')
    assert not allowed('windrow_centerline.ros.node', 'windrow_centerline.sim.synthetic')
    assert not allowed('windrow_centerline.ros.node', 'windrow_centerline.evaluation.hil')
    assert allowed('windrow_centerline.ros_tools.bag_replay', 'windrow_centerline.evaluation.hil')


CORE = ('windrow_centerline.detection.detector', 'windrow_centerline.detection.lending',
        'windrow_centerline.detection.agreement', 'windrow_centerline.guidance.pipeline',
        'windrow_centerline.io.cloud', 'windrow_centerline.io.cdr', 'windrow_centerline.io.pcd',
        'windrow_centerline.io.urdf', 'windrow_centerline.evaluation.metrics', 'windrow_centerline.params',
        'windrow_centerline.settings')


@pytest.mark.parametrize('heavy', ['rclpy', 'rosbags', 'matplotlib'])
def test_the_core_pulls_in_no_ros_bags_or_plots(heavy):
    code = f"import sys; import {', '.join(CORE)}; print(sorted(m for m in sys.modules if m.split('.')[0] == '{heavy}'))"
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.strip() == '[]', result.stdout


@pytest.mark.parametrize('module', ['windrow_centerline.ros.node', 'windrow_centerline.evaluation.sweep',
                                    'windrow_centerline.cli.evaluate'])
def test_dask_is_the_offline_tools_own(module):
    if module.startswith('windrow_centerline.ros'):
        pytest.importorskip('rclpy', reason='rclpy is not installed in this environment (the core-only one)')
    # only where jobs go to a cluster (cli/cluster.py, when a Runner starts): never the node
    code = f"import sys; import {module}; print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))"
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120, check=True)
    assert result.stdout.strip() == '[]', result.stdout
