"""The one table of the node's parameters (``parameters.yaml`` beside this file), each value's
check, and what is generated from the table.

The node declares its parameters from PARAMETERS. Generated from the table by ``make params``,
and checked by a test to match it: ``config/windrow_centerline*.yaml``, the table in
``docs/parameters.md`` and the settings classes' fields (``settings_fields.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from pathlib import Path
import textwrap
from typing import Any, Iterable, Mapping

import yaml

from windrow_centerline import topics
from windrow_centerline.errors import SettingsError


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    """One ROS parameter: its type, default, allowed range and meaning (one sentence, with its unit)."""

    name: str
    type: str  # 'double' | 'integer' | 'bool' | 'string' | 'string_array'
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    detector: bool = False  # part of DetectorSettings (changeable live)
    guidance: bool = False  # part of GuidanceSettings (changeable live)
    group: str = ''  # what the parameter belongs to (GROUPS)
    lidar_default: Any = None  # per sensor parameters: the default for a LiDAR, if not ``default``


# What the parameters belong to, in the order the table and the params file give them.
GROUPS = ('input and frames', 'per sensor', 'grid', 'detector', 'guidance', 'steering', 'outputs', 'reference node')
# Declared once per sensor, as <sensor>.<name> (SENSOR_SPECS), not as the name itself.
SENSOR_GROUP = 'per sensor'
# The reference node's interface (its one-sensor mode), left out of the generated params files.
REFERENCE_GROUP = 'reference node'
DESCRIPTION_LIMIT = 160  # characters: what `ros2 param describe` shows stays one line of sense


TABLE_FILE = Path(__file__).with_name('parameters.yaml')


def _load_table(path: Path) -> tuple[ParamSpec, ...]:
    """The parameter table: ``path`` holds, per group, each parameter's fields (see its header)."""
    specs = []
    for group, entries in yaml.safe_load(path.read_text()).items():
        for name, entry in entries.items():
            low, high = entry.get('range', (None, None))
            applies = set(entry.get('applies', ()))
            specs.append(ParamSpec(name=name, type=entry['type'], default=entry['default'],
                                   description=entry['description'], minimum=low, maximum=high,
                                   choices=tuple(entry.get('choices', ())), read_only='read_only' in applies,
                                   detector='detector' in applies, guidance='guidance' in applies, group=group,
                                   lidar_default=entry.get('lidar_default')))
    return tuple(specs)


_TABLE = _load_table(TABLE_FILE)
PARAMETERS: tuple[ParamSpec, ...] = tuple(spec for spec in _TABLE if spec.group != SENSOR_GROUP)
SPECS: Mapping[str, ParamSpec] = {spec.name: spec for spec in PARAMETERS}
SENSOR_PARAMETERS: tuple[ParamSpec, ...] = tuple(spec for spec in _TABLE if spec.group == SENSOR_GROUP)
SENSOR_SPECS: Mapping[str, ParamSpec] = {spec.name: spec for spec in SENSOR_PARAMETERS}

# The paper's method, where our defaults differ from it (README: "The paper's behaviour").
PAPER_VALUES: Mapping[str, Any] = {
    'centerline_fit': 'moving_average', 'ground_model': 'none', 'stereo_ground_model': 'none', 'ridge_selection': 'all',
    'min_ridge_height': 0.0, 'min_line_rows': 1, 'row_centroid': 'cells', 'edge_ground_tilt': False,
    'line_window': 0.0,
}
# ... and per sensor: the paper's clouds came filtered by the dataset's tooling, not by the node.
PAPER_SENSOR_VALUES: Mapping[str, Any] = {'filter': False}
MAX_GRID_CELLS = 1_000_000


# The frames the rig's drivers stamp their clouds with (the node itself takes header.frame_id).
DEFAULT_SENSOR_FRAMES = {'ouster': 'os_sensor', 'zed': 'zed_left_camera_frame'}


# The params files' key: the node of this name in any namespace (the reference-node mode runs it
# in /ouster, /zed; a plain 'windrow_centerline:' key would not reach it there).
PARAMS_FILE_KEY = f'/**/{topics.NODE_NAME}'


def sensor_topic_param(sensor: str) -> str:
    return f'{sensor}.input_topic'


def sensor_default(spec: ParamSpec, stereo: bool) -> Any:
    """A per sensor parameter's default for a stereo sensor or a LiDAR."""
    return spec.default if stereo or spec.lidar_default is None else spec.lidar_default


def sensor_spec(name: str) -> ParamSpec | None:
    """The spec of ``<sensor>.<parameter>`` (named so in its messages), or None."""
    sensor, _, parameter = name.rpartition('.')
    spec = SENSOR_SPECS.get(parameter)
    return replace(spec, name=name) if spec is not None and sensor else None


@dataclass(frozen=True)
class CloudFilter:
    """One sensor's cloud filter (the per sensor parameters): applied to the points near the grid."""

    enabled: bool
    voxel: float  # [m]
    min_points: int
    max_range: float  # [m]; 0: no limit

    @classmethod
    def for_sensor(cls, sensor: str, stereo: bool, values: Mapping[str, Any] | None = None) -> CloudFilter:
        """The filter of ``sensor`` from ``values`` (``<sensor>.filter`` ...), defaults where absent;
        each value checked, with a message naming it."""
        values = values or {}
        got = {}
        for spec in SENSOR_PARAMETERS:
            name = f'{sensor}.{spec.name}'
            got[spec.name] = values.get(name, sensor_default(spec, stereo))
            check_value(replace(spec, name=name), got[spec.name])
        return cls(**{key: got[name] for name, key in FILTER_PARAMETERS.items()})


# Each per sensor parameter's CloudFilter field.
FILTER_PARAMETERS = {'filter': 'enabled', 'filter_voxel': 'voxel', 'filter_min_points': 'min_points',
                     'filter_max_range': 'max_range'}


def check_value(spec: ParamSpec, value: Any) -> None:
    """Type, range and choice check of one value, with a message naming the parameter."""
    kinds = {'double': (int, float), 'integer': (int,), 'bool': (bool,), 'string': (str,)}
    if spec.type == 'string_array' and not (isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)):
        msg = f'{spec.name} must be a list of strings, got {value!r}'
        raise SettingsError(msg)
    expected = kinds.get(spec.type)
    if expected is not None:
        wrong_bool = isinstance(value, bool) and spec.type != 'bool'
        if not isinstance(value, expected) or wrong_bool:
            msg = f'{spec.name} must be {"an" if spec.type[0] in "aeiou" else "a"} {spec.type}, got {value!r}'
            raise SettingsError(msg)
    if spec.type == 'double' and not math.isfinite(value):
        msg = f'{spec.name} must be finite, got {value!r}'
        raise SettingsError(msg)
    if spec.minimum is not None and value < spec.minimum:
        msg = f'{spec.name} must be >= {spec.minimum}, got {value!r}'
        raise SettingsError(msg)
    if spec.maximum is not None and value > spec.maximum:
        msg = f'{spec.name} must be <= {spec.maximum}, got {value!r}'
        raise SettingsError(msg)
    if spec.choices and value not in spec.choices:
        msg = f"{spec.name} must be one of {', '.join(spec.choices)}, got {value!r}"
        raise SettingsError(msg)


def check_parameter(name: str, value: Any) -> None:
    """Validate one node parameter value on its own (cross-checks are the settings classes')."""
    spec = SPECS.get(name) or sensor_spec(name)
    if spec is not None:
        check_value(spec, value)
    elif name.endswith('.input_topic') and (not isinstance(value, str) or not value):
        msg = f'{name} must be a non-empty topic name, got {value!r}'
        raise SettingsError(msg)


def defaults() -> dict[str, Any]:
    return {spec.name: spec.default for spec in PARAMETERS}


# ----- generated documents -----------------------------------------------------------------

# Plain strings that a YAML 1.1 or 1.2 reader or ROS's own params parser would read as a bool, null
# or number: quoted in the params file, so that each value reads back as the string it is.
_AMBIGUOUS_WORDS = frozenset({'y', 'n', 'yes', 'no', 'on', 'off', 'true', 'false', 'null', '~'})


def _reads_as_other_than_text(text: str) -> bool:
    if text.lower() in _AMBIGUOUS_WORDS:
        return True
    try:
        float(text.replace('_', ''))
    except ValueError:
        return False
    return True


class _ParamsDumper(yaml.SafeDumper):
    """PyYAML's safe dumper in the params file's style: mappings as blocks, lists in one line, and
    strings quoted wherever a reader could take them for something else."""


def _represent_text(dumper: yaml.SafeDumper, text: str) -> yaml.Node:
    # a line break or control character (NEL, LS, a tab) is folded to a space unless escaped, which
    # only double quotes do
    if not text.isprintable():
        style: str | None = '"'
    else:
        style = "'" if _reads_as_other_than_text(text) else None
    return dumper.represent_scalar('tag:yaml.org,2002:str', text, style=style)


def _represent_list(dumper: yaml.SafeDumper, items: list[Any]) -> yaml.Node:
    return dumper.represent_sequence('tag:yaml.org,2002:seq', items, flow_style=True)


def _represent_mapping(dumper: yaml.SafeDumper, mapping: dict[str, Any]) -> yaml.Node:
    return dumper.represent_mapping('tag:yaml.org,2002:map', mapping.items(), flow_style=False)


_ParamsDumper.add_representer(str, _represent_text)
_ParamsDumper.add_representer(list, _represent_list)
_ParamsDumper.add_representer(tuple, _represent_list)
_ParamsDumper.add_representer(dict, _represent_mapping)


def _dump(document: Any) -> str:
    return yaml.dump(document, Dumper=_ParamsDumper, sort_keys=False, allow_unicode=True, width=1 << 16)


def yaml_value(value: Any) -> str:
    """One value as the params file writes it (``'on'``, ``[ouster, zed]``, ``0.3``)."""
    return _dump({'v': value})[len('v: '):].rstrip('\n')


def params_document(values: Mapping[str, Any] | None = None, sensors: Iterable[str] | None = None,
                    sensor_values: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The params file's content: ``values`` over the defaults, each of ``sensors`` with its topic and
    its per sensor parameters (``sensor_values`` given every sensor, else their defaults)."""
    merged = defaults()
    merged.update(values or {})
    sensor_list = list(sensors if sensors is not None else merged['sensors'])
    merged['sensors'] = sensor_list
    body: dict[str, Any] = {}
    for spec in PARAMETERS:
        if spec.group == REFERENCE_GROUP:
            continue  # given on the command line; here, input_topic: '' would override a -p before the file
        body[spec.name] = list(merged[spec.name]) if spec.type == 'string_array' else merged[spec.name]
        if spec.name == 'sensors':
            for sensor in sensor_list:
                topic = merged.get(sensor_topic_param(sensor), topics.sensor_topic_default(sensor))
                stereo = sensor in merged['stereo_sensors']
                body[sensor] = {'input_topic': topic, **{
                    per_sensor.name: (sensor_values or {}).get(per_sensor.name, sensor_default(per_sensor, stereo))
                    for per_sensor in SENSOR_PARAMETERS}}
    return {PARAMS_FILE_KEY: {'ros__parameters': body}}


def params_yaml(values: Mapping[str, Any] | None = None, sensors: Iterable[str] | None = None,
                sensor_values: Mapping[str, Any] | None = None) -> str:
    """A ROS 2 params file (the form --params-file takes) of :func:`params_document`, written by PyYAML,
    with each parameter's description and each group's heading as comments above it."""
    lines = ['# windrow_centerline node parameters (generated by windrow_centerline_params; see docs/parameters.md).']
    for line in _dump(params_document(values, sensors, sensor_values)).splitlines():
        name = line[4:].partition(':')[0] if line.startswith('    ') and line[4] != ' ' else ''
        spec = SPECS.get(name)
        if spec is not None:
            if spec is first_of_group(spec.group):
                lines.append(f'    # --- {spec.group} ---')
            lines.append(f'    # {spec.description}')
        lines.append(line)
    return '\n'.join(lines) + '\n'


def first_of_group(group: str) -> ParamSpec:
    return next(spec for spec in PARAMETERS if spec.group == group)


def _allowed(spec: ParamSpec) -> str:
    if spec.choices:
        return ' / '.join(f'`{c}`' for c in spec.choices)
    if spec.minimum is not None and spec.maximum is not None and spec.type == 'integer':
        return f'{int(spec.minimum)} .. {int(spec.maximum)}'
    if spec.minimum is not None and spec.maximum is not None:
        return f'{spec.minimum:g} .. {spec.maximum:g}'
    return ''


def markdown_table() -> str:
    """The full parameter table of docs/parameters.md, a table per group."""
    out = []
    for group in GROUPS:
        rows = [f'### {group.capitalize()}', '', '| parameter | type | default | range | live | description |',
                '|---|---|---|---|---|---|']
        for spec in (s for s in _TABLE if s.group == group):
            text = spec.description.replace('<', '&lt;')  # <sensor> is not an HTML tag
            live = 'no' if spec.read_only else 'yes'
            name, default = spec.name, f'`{yaml_value(spec.default)}`'
            if spec.group == SENSOR_GROUP:
                name = f'<sensor>.{name}'
                if spec.lidar_default is not None:
                    default = f'stereo: {default}, LiDAR: `{yaml_value(spec.lidar_default)}`'
            rows.append(f'| `{name}` | {spec.type} | {default} | {_allowed(spec)} | {live} | {text} |')
            if spec.name == 'sensors':
                rows.append('| `<sensor>.input_topic` | string | '
                            + ', '.join(f'{s}: `{t}`' for s, t in topics.DEFAULT_SENSOR_TOPICS.items())
                            + ', others: `/<sensor>/points` |  | no | PointCloud2 input topic of each sensor. |')
        out.append('\n'.join(rows))
    return '\n\n'.join(out) + '\n'


# The settings classes' fields, one per parameter that ``applies`` to them (settings_fields.py).
SETTINGS_FIELDS = (('DetectorFields', 'detector', 'The detector'), ('GuidanceFields', 'guidance', 'The guidance'))
_PYTHON_TYPES = {'double': 'float', 'integer': 'int', 'bool': 'bool', 'string': 'str', 'string_array': 'tuple[str, ...]'}


def _python_default(spec: ParamSpec) -> str:
    return repr(tuple(spec.default) if spec.type == 'string_array' else spec.default)


def settings_fields_source() -> str:
    """settings_fields.py: a frozen dataclass per settings class, a typed field per parameter
    with the table's default and description (what generate_parameter_library writes for C++)."""
    out = ['# Generated from parameters.yaml by `make params` (windrow_centerline_params --format settings).',
           '# Do not edit: change the table, then regenerate; a test fails while this file is stale.',
           '"""The typed fields of the settings classes (settings.py adds their checks), one per parameter."""',
           '', 'from __future__ import annotations', '', 'from dataclasses import dataclass']
    for name, member, what in SETTINGS_FIELDS:
        out += ['', '', '@dataclass(frozen=True)', f'class {name}:',
                f'    """{what} parameters of the table (parameters.yaml), with their defaults."""', '']
        for spec in (s for s in PARAMETERS if getattr(s, member)):
            text = spec.description.replace('\\', '\\\\').replace('"', '\\"')
            if spec.choices:
                text += f" One of: {', '.join(spec.choices)}."
            out += [f'    {spec.name}: {_PYTHON_TYPES[spec.type]} = {_python_default(spec)}',
                    *textwrap.wrap(f'"""{text}"""', 116, initial_indent='    ', subsequent_indent='    ')]
    return '\n'.join(out) + '\n'
