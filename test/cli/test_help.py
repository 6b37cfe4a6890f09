"""Every console script answers --help at once, in this process and without starting ROS (the
node's own --help is its entry point's: ROS arguments go to rclpy)."""

from __future__ import annotations

import importlib
from pathlib import Path
import re

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPTS = dict(re.findall(r"'(windrow_centerline_\w+) = ([\w.]+):main'", (REPO / 'setup.py').read_text()))
# cli/ holds entry points only: the console scripts, and the HIL floor's listener (python -m)
MODULE_ONLY = {'windrow_centerline.cli.listen_floor': 'windrow_centerline.cli.listen_floor'}


def test_every_module_of_cli_is_an_entry_point():
    modules = {f'windrow_centerline.cli.{p.stem}' for p in (REPO / 'windrow_centerline' / 'cli').glob('*.py')
               if p.stem != '__init__'}
    assert modules == set(SCRIPTS.values()) | set(MODULE_ONLY.values())


@pytest.mark.parametrize('script', sorted(set(SCRIPTS) - {'windrow_centerline_node'} | set(MODULE_ONLY)))
def test_every_tool_answers_help(script, capsys):
    module = importlib.import_module({**SCRIPTS, **MODULE_ONLY}[script])
    with pytest.raises(SystemExit) as exited:
        module.main(['--help'])
    assert exited.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f'usage: {script} ') and 'options:' in out


def test_the_node_module_imports_without_starting_ros():
    module = importlib.import_module(SCRIPTS['windrow_centerline_node'])
    assert callable(module.main)
