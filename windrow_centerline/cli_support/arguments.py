"""Detector settings from a command line: a node params file, ``--set NAME=VALUE`` and
``--sweep NAME=V1,V2`` (the evaluation and accuracy commands share them); and the simulated
windrow's irregularity (``--meander``, ``--section``: the accuracy and slice commands). No rclpy.

Values are typed by the parameter table; a string array is written with its items joined
by ``+`` (``stereo_sensors=zed+zed_rear``; ``stereo_sensors=`` is the empty list).
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path
from typing import Any, Iterable

import yaml

from windrow_centerline import params, topics
from windrow_centerline.errors import SettingsError
from windrow_centerline.settings import DetectorSettings


def parse_value(name: str, text: str) -> Any:
    """A detector parameter's value from text (a per sensor one as ``<sensor>.<name>``), typed by
    the parameter table."""
    spec = params.SPECS.get(name) or params.sensor_spec(name)
    if spec is None or not spec.detector:
        known = ', '.join([s.name for s in params.PARAMETERS if s.detector]
                          + [f'<sensor>.{s.name}' for s in params.SENSOR_PARAMETERS])
        msg = f"'{name}' is not a detector parameter (one of: {known})"
        raise SettingsError(msg)
    try:
        if spec.type == 'double':
            return float(text)
        if spec.type == 'integer':
            return int(text)
        if spec.type == 'bool':
            if text.lower() not in ('true', 'false', '1', '0'):
                raise ValueError(text)
            return text.lower() in ('true', '1')
    except ValueError as err:
        msg = f'{name} takes a {spec.type}, got {text!r}'
        raise SettingsError(msg) from err
    if spec.type == 'string_array':
        return [item for item in text.split('+') if item]
    return text


def params_file_values(path: Path) -> dict[str, Any]:
    """Detector values from a ROS params file: its section for this node (any namespace), for
    every node (/**), or for the reference node (its params files carry over)."""
    try:
        document = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as err:
        msg = f'cannot read params file {path}: {err}'
        raise SettingsError(msg) from err
    if not isinstance(document, dict):
        msg = f'{path} is not a params file: its top level is a {type(document).__name__}, not a mapping'
        raise SettingsError(msg)
    for key in (params.PARAMS_FILE_KEY, topics.NODE_NAME, f'/{topics.NODE_NAME}', '/**',
                *topics.reference_node_keys()):
        section = document.get(key, {}).get('ros__parameters') if isinstance(document.get(key), dict) else None
        if section is not None:
            values = {k: v for k, v in section.items() if k in params.SPECS and params.SPECS[k].detector}
            # a sensor's own parameters sit in its block (zed: {filter: true}), as ROS nests them
            values.update({f'{sensor}.{k}': v for sensor, block in section.items() if isinstance(block, dict)
                           for k, v in block.items() if k in params.SENSOR_SPECS})
            return values
    msg = f'{path} has no {topics.NODE_NAME}: ros__parameters section'
    raise SettingsError(msg)


def _split(item: str, option: str, form: str) -> tuple[str, str]:
    name, sep, text = item.partition('=')
    if not sep or not name:
        msg = f'{option} takes {form}, got {item!r}'
        raise SettingsError(msg)
    return name, text


def values_from(params_file: Path | None, overrides: Iterable[str]) -> dict[str, Any]:
    """The params file's detector values (if any) with each ``NAME=VALUE`` of ``overrides`` on top."""
    values = params_file_values(params_file) if params_file is not None else {}
    for item in overrides:
        name, text = _split(item, '--set', 'NAME=VALUE')
        values[name] = parse_value(name, text)
    return values


def sweep_combinations(base: dict[str, Any], sweeps: Iterable[str]) -> tuple[list[str], list[dict[str, Any]]]:
    """(the swept names, every combination of ``NAME=V1,V2`` values on top of ``base``), each
    checked as a whole so a bad combination is refused before any work."""
    grid = []
    for item in sweeps:
        name, texts = _split(item, '--sweep', 'NAME=V1,V2,...')
        grid.append([(name, parse_value(name, text)) for text in texts.split(',')])
    combos = [dict(base, **dict(choice)) for choice in itertools.product(*grid)] if grid else [dict(base)]
    for values in combos:
        DetectorSettings.from_values(values)
    return [choices[0][0] for choices in grid], combos


def add_irregularity_arguments(parser: argparse.ArgumentParser) -> None:
    """``--meander`` and ``--section``: the simulated windrow's irregularity (sim.scenarios.build)."""
    parser.add_argument('--meander', type=float, metavar='M',
                        help="RMS [m] of the followed windrow centre's meander, the seed's drawn shape kept "
                             '(default: the scenario\'s own, 0.02; irregular and irregular_stress 0.06)')
    parser.add_argument('--section', type=float, metavar='SHARE',
                        help="RMS share of its width and height variation, the drawn shapes kept (default: the "
                             "scenario's own, 0.08; irregular 0.10, irregular_stress 0.25; the real frame pair's windrow reads "
                             "as 0.08 "
                             'or less)')


def irregularity_text(meander: float | None, section: float | None) -> str:
    """', meander 0.06 m, section +-8 %' for what was set, '' for neither."""
    parts = ([f'meander {meander:g} m'] if meander is not None else []) + \
        ([f'section +-{section * 100:g} %'] if section is not None else [])
    return ''.join(f', {part}' for part in parts)
