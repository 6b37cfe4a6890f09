"""The one table of the node's parameters, and the frozen settings the detector runs with.

PARAMETERS is read from ``parameters.yaml`` beside this file (the declarative table); the node
declares its parameters from it, and ``config/windrow_centerline*.yaml`` and the table in
``docs/parameters.md`` are generated from it (``make params``); a test checks they still match.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, make_dataclass, replace
import functools
import math
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import yaml

from windrow_centerline import topics
from windrow_centerline.errors import SettingsError


@dataclass(frozen=True)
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
GROUPS = ('input and frames', 'per sensor', 'grid', 'detector', 'guidance', 'outputs', 'reference node')
# Declared once per sensor, as <sensor>.<name> (SENSOR_SPECS), not as the name itself.
SENSOR_GROUP = 'per sensor'
# The reference node's interface (its one-sensor mode), left out of the generated params files.
REFERENCE_GROUP = 'reference node'
GROUND_MODELS = ('none', 'row_line', 'grid_slope', 'lidar_rows')
DESCRIPTION_LIMIT = 160  # characters: what `ros2 param describe` shows stays one line of sense


TABLE_FILE = Path(__file__).with_name('parameters.yaml')


def _load_table(path: Path) -> tuple[ParamSpec, ...]:
    """The parameter table: ``path`` holds, per group, each parameter's fields (see its header)."""
    specs = []
    for group, entries in yaml.safe_load(path.read_text()).items():
        for name, entry in entries.items():
            low, high = entry.get('range', (None, None))
            applies = set(entry.get('applies', ()))
            specs.append(ParamSpec(name, entry['type'], entry['default'], entry['description'], low, high,
                                   tuple(entry.get('choices', ())), 'read_only' in applies, 'detector' in applies,
                                   'guidance' in applies, group, entry.get('lidar_default')))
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
            _check_value(replace(spec, name=name), got[spec.name])
        return cls(**{key: got[name] for name, key in FILTER_PARAMETERS.items()})


# Each per sensor parameter's CloudFilter field.
FILTER_PARAMETERS = {'filter': 'enabled', 'filter_voxel': 'voxel', 'filter_min_points': 'min_points',
                     'filter_max_range': 'max_range'}


class _Settings:
    """A frozen group of parameters from the table: each value checked against its spec."""

    def _check_each(self) -> None:
        for item in fields(self):  # type: ignore[arg-type]
            if item.name not in SPECS:
                continue  # not a parameter (DetectorSettings.stereo)
            spec, value = SPECS[item.name], getattr(self, item.name)
            if spec.type == 'string_array' and isinstance(value, list):  # a ROS string array; frozen: a tuple
                value = tuple(value)
                object.__setattr__(self, item.name, value)
            _check_value(spec, value)  # a lone string is refused here

    @classmethod
    def from_values(cls, values: Mapping[str, Any]):  # noqa: ANN206 - the subclass
        """Settings from parameter values; names not in this group are ignored."""
        names = {item.name for item in fields(cls)} & set(SPECS)  # type: ignore[arg-type]
        return cls(**{k: v for k, v in values.items() if k in names})


class _AlongAxis:
    """A grid figure along the lateral or the forward direction: the x_* or the y_* parameter,
    whichever target-frame axis that direction is (forward_axis)."""

    def __init__(self, direction: str, figure: str) -> None:
        self.lateral, self.figure = direction == 'lateral', figure

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, settings: DetectorSettings | None, owner: type | None = None) -> Any:
        if settings is None:
            return self
        on_x = self.lateral == (settings.forward_axis == 'y')
        value = getattr(settings, ('x_' if on_x else 'y_') + self.figure)
        settings.__dict__[self.name] = value  # kept: the detector asks dozens of times per cloud
        return value


class _DetectorRules(_Settings):
    """What DetectorSettings checks and derives beyond its fields (which come from the table)."""

    def __post_init__(self) -> None:
        self._check_each()
        if self.x_min >= self.x_max:
            msg = f'x_min ({self.x_min}) must be less than x_max ({self.x_max})'
            raise SettingsError(msg)
        if self.y_min >= self.y_max:
            msg = f'y_min ({self.y_min}) must be less than y_max ({self.y_max})'
            raise SettingsError(msg)
        if self.lateral_cells * self.forward_cells > MAX_GRID_CELLS:
            msg = (
                f'grid of {self.lateral_cells} x {self.forward_cells} cells is over '
                f'{MAX_GRID_CELLS}: raise x_grid_resolution / y_grid_resolution'
            )
            raise SettingsError(msg)

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> DetectorSettings:
        """Settings from parameter values, with the filters of the sensors that ``values`` gives
        any ``<sensor>.filter*`` of (the others: their defaults); other names are ignored."""
        names = {item.name for item in fields(cls)} & set(SPECS)  # type: ignore[arg-type]
        chosen = {k: v for k, v in values.items() if k in names}
        stereo = values.get('stereo_sensors', SPECS['stereo_sensors'].default)
        given = sorted({name.rpartition('.')[0] for name in values if sensor_spec(name) is not None})
        filters = tuple((sensor, CloudFilter.for_sensor(sensor, sensor in stereo, values)) for sensor in given)
        return cls(**chosen, filters=filters)

    @classmethod
    def paper(cls, **changes: Any) -> DetectorSettings:
        """The paper's and reference node's method exactly (no cloud filter on the default
        sensors), with ``changes``."""
        sensors = dict.fromkeys((*SPECS['sensors'].default, *SPECS['stereo_sensors'].default))
        values = {f'{sensor}.{name}': value for sensor in sensors for name, value in PAPER_SENSOR_VALUES.items()}
        filters = tuple((sensor, CloudFilter.for_sensor(sensor, True, values)) for sensor in sensors)
        return cls(**{**PAPER_VALUES, 'filters': filters, **changes})

    def for_sensor(self, sensor: str) -> DetectorSettings:
        """The settings the clouds of ``sensor`` are detected with: for a stereo sensor,
        ground_model is stereo_ground_model and ``stereo`` is set (its rows' noise grows with range);
        ``cloud_filter`` is the sensor's filter (``filters``, else its default), None when off."""
        return _sensor_settings(self, sensor)

    def filter_of(self, sensor: str) -> CloudFilter:
        """The filter ``sensor``'s clouds get (on or off): from ``filters``, else the default."""
        given = dict(self.filters).get(sensor)
        return given if given is not None else CloudFilter.for_sensor(sensor, sensor in self.stereo_sensors)

    # The grid in (lateral, forward) terms, whichever target axis is forward.
    lateral_min = _AlongAxis('lateral', 'min')
    lateral_max = _AlongAxis('lateral', 'max')
    lateral_resolution = _AlongAxis('lateral', 'grid_resolution')
    forward_min = _AlongAxis('forward', 'min')
    forward_max = _AlongAxis('forward', 'max')
    forward_resolution = _AlongAxis('forward', 'grid_resolution')

    @functools.cached_property
    def lateral_axis_index(self) -> int:
        """The lateral axis of the target frame: 0 (x) or 1 (y); the forward one is the other."""
        return 0 if self.forward_axis == 'y' else 1

    @functools.cached_property
    def forward_axis_index(self) -> int:
        return 1 - self.lateral_axis_index

    # The reference node sizes the grid as floor(span / resolution) + 1 cells; the last
    # cell only catches points exactly on the upper bound. Kept for identical numbers.
    @functools.cached_property
    def lateral_cells(self) -> int:
        return int((self.lateral_max - self.lateral_min) / self.lateral_resolution) + 1

    @functools.cached_property
    def forward_cells(self) -> int:
        return int((self.forward_max - self.forward_min) / self.forward_resolution) + 1

    # Computed once per settings object (the detector asks per cloud), read-only since shared.
    @functools.cached_property
    def row_centres(self) -> np.ndarray:
        """Forward position [m] of each grid row's centre."""
        return _read_only(self.forward_min + (np.arange(self.forward_cells) + 0.5) * self.forward_resolution)

    @functools.cached_property
    def lateral_centres(self) -> np.ndarray:
        """Lateral position [m] of each grid column's centre."""
        return _read_only(self.lateral_min + (np.arange(self.lateral_cells) + 0.5) * self.lateral_resolution)

    @functools.cached_property
    def ridge_radius(self) -> float:
        return min(self.x_grid_resolution, self.y_grid_resolution) * 0.7


_PYTHON_TYPES = {'double': float, 'integer': int, 'bool': bool, 'string': str, 'string_array': tuple}


def _settings_class(name: str, rules: type, member: str, doc: str, extra: tuple = ()) -> type:
    """A frozen dataclass of the table's parameters that ``member`` ('detector' or 'guidance')
    marks, defaults from the table, then the ``extra`` fields (not parameters); ``rules`` gives the
    checks beyond each value's."""
    members = [(spec.name, _PYTHON_TYPES[spec.type],
                field(default=tuple(spec.default) if spec.type == 'string_array' else spec.default))
               for spec in PARAMETERS if getattr(spec, member)] + list(extra)
    made = make_dataclass(name, members, bases=(rules,), frozen=True, namespace={'__doc__': doc})
    made.__module__ = __name__  # so pickle finds it (the worker processes of the offline tools)
    return made


# Not parameters: the sensors' filters given by <sensor>.filter* ((sensor, CloudFilter) pairs); and
# what for_sensor sets: whether the sensor is stereo (stereo_sensors), its filter (None: off).
_SENSOR_FIELDS = (('filters', tuple, field(default=())), ('stereo', bool, field(default=False)),
                  ('cloud_filter', Any, field(default=None)))
DetectorSettings = _settings_class('DetectorSettings', _DetectorRules, 'detector',
                                   'Everything the detector needs, validated as a whole; build a new one to change it.',
                                   _SENSOR_FIELDS)


def _read_only(values: np.ndarray) -> np.ndarray:
    values.setflags(write=False)
    return values


@functools.lru_cache(maxsize=1024)
def _sensor_settings(settings: DetectorSettings, sensor: str) -> DetectorSettings:
    # cached: the node asks per cloud, and building settings validates every field
    stereo = sensor in settings.stereo_sensors
    ground_model = settings.stereo_ground_model if stereo else settings.ground_model
    cloud_filter = settings.filter_of(sensor)
    cloud_filter = cloud_filter if cloud_filter.enabled else None
    if (stereo, ground_model, cloud_filter) == (settings.stereo, settings.ground_model, settings.cloud_filter):
        return settings
    return replace(settings, ground_model=ground_model, stereo=stereo, cloud_filter=cloud_filter)


class _GuidanceRules(_Settings):
    def __post_init__(self) -> None:
        self._check_each()


GuidanceSettings = _settings_class('GuidanceSettings', _GuidanceRules, 'guidance',
                                   'Fusion, tracking, look-ahead and windrow-state parameters, validated as a whole.')


def _check_value(spec: ParamSpec, value: Any) -> None:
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
    """Validate one node parameter value on its own (cross-checks are DetectorSettings')."""
    spec = SPECS.get(name) or sensor_spec(name)
    if spec is not None:
        _check_value(spec, value)
    elif name.endswith('.input_topic') and (not isinstance(value, str) or not value):
        msg = f'{name} must be a non-empty topic name, got {value!r}'
        raise SettingsError(msg)


def defaults() -> dict[str, Any]:
    return {spec.name: spec.default for spec in PARAMETERS}


# ----- generated documents -----------------------------------------------------------------

def _yaml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'" if value == '' or value in ('x', 'y') else value
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return '[' + ', '.join(_yaml_scalar(v) for v in value) + ']'
    return str(value)


def params_yaml(values: Mapping[str, Any] | None = None, sensors: Iterable[str] | None = None,
                sensor_values: Mapping[str, Any] | None = None) -> str:
    """A ROS 2 params file with ``values`` over the defaults (the form --params-file takes);
    ``sensor_values``: per sensor parameters given every sensor (else their defaults)."""
    merged = defaults()
    merged.update(values or {})
    sensor_list = list(sensors if sensors is not None else merged['sensors'])
    merged['sensors'] = sensor_list
    lines = [
        '# windrow_centerline node parameters (generated by windrow_centerline_params; see docs/parameters.md).',
        f'{PARAMS_FILE_KEY}:',
        '  ros__parameters:',
    ]
    for spec in PARAMETERS:
        if spec.group == REFERENCE_GROUP:
            continue  # given on the command line; here, input_topic: '' would override a -p before the file
        if spec is first_of_group(spec.group):
            lines.append(f'    # --- {spec.group} ---')
        lines.append(f'    # {spec.description}')
        lines.append(f'    {spec.name}: {_yaml_scalar(merged[spec.name])}')
        if spec.name == 'sensors':
            for sensor in sensor_list:
                topic = merged.get(sensor_topic_param(sensor), topics.sensor_topic_default(sensor))
                lines.append(f'    {sensor}:')
                lines.append(f'      input_topic: {topic}')
                for per_sensor in SENSOR_PARAMETERS:
                    value = (sensor_values or {}).get(per_sensor.name, sensor_default(
                        per_sensor, sensor in merged['stereo_sensors']))
                    lines.append(f'      {per_sensor.name}: {_yaml_scalar(value)}')
    return '\n'.join(lines) + '\n'


def first_of_group(group: str) -> ParamSpec:
    return next(spec for spec in PARAMETERS if spec.group == group)


def _allowed(spec: ParamSpec) -> str:
    if spec.choices:
        return ' / '.join(f'`{c}`' for c in spec.choices)
    if spec.minimum is not None and spec.type == 'integer':
        return f'{int(spec.minimum)} .. {int(spec.maximum)}'
    if spec.minimum is not None:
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
            name, default = spec.name, f'`{_yaml_scalar(spec.default)}`'
            if spec.group == SENSOR_GROUP:
                name = f'<sensor>.{name}'
                if spec.lidar_default is not None:
                    default = f'stereo: {default}, LiDAR: `{_yaml_scalar(spec.lidar_default)}`'
            rows.append(f'| `{name}` | {spec.type} | {default} | {_allowed(spec)} | {live} | {text} |')
            if spec.name == 'sensors':
                rows.append('| `<sensor>.input_topic` | string | '
                            + ', '.join(f'{s}: `{t}`' for s, t in topics.DEFAULT_SENSOR_TOPICS.items())
                            + ', others: `/<sensor>/points` |  | no | PointCloud2 input topic of each sensor. |')
        out.append('\n'.join(rows))
    return '\n\n'.join(out) + '\n'
