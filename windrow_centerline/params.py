"""The one table of the node's parameters, and the frozen settings the detector runs with.

The node declares its parameters from PARAMETERS, ``config/windrow_centerline.yaml``
and the README's table are generated from it (``windrow_centerline_params``),
and a test checks that the committed copies still match.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
import functools
import math
from typing import Any, Iterable, Mapping

import numpy as np

from windrow_centerline.errors import SettingsError

NODE_NAME = 'windrow_centerline'

# Default input topics of the sensors the rig carries; any other sensor name gets /<name>/points.
DEFAULT_SENSOR_TOPICS = {
    'ouster': '/ouster/points',
    'zed': '/zed/zed_node/point_cloud/cloud_registered',
}


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter: its type, default, allowed range and meaning."""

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


GROUND_MODELS = ('none', 'row_line', 'grid_slope', 'lidar_rows')

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec('sensors', 'string_array', ['ouster', 'zed'],
              'Sensor names; each gets <sensor>.input_topic and ~/<sensor>/... outputs.',
              read_only=True),
    ParamSpec('stereo_sensors', 'string_array', ['zed'],
              'Sensors whose clouds are stereo depth: their ground reference is stereo_ground_model and their '
              'row noise grows with the square of range (fusion); others are taken as LiDAR.',
              detector=True, guidance=True),
    ParamSpec('urdf_file', 'string', '',
              'URDF with the rig extrinsics; empty: robot_description, else the packaged rig URDF.',
              read_only=True),
    ParamSpec('robot_description', 'string', '',
              'URDF text (as robot_state_publisher takes it), used when urdf_file is empty.',
              read_only=True),
    ParamSpec('target_frame', 'string', 'base_link',
              'Vehicle frame the grid and all outputs are in.', read_only=True),
    ParamSpec('qos_reliability', 'string', 'best_effort',
              'Input subscription reliability; drivers publish best_effort.',
              choices=('best_effort', 'reliable'), read_only=True),
    ParamSpec('qos_depth', 'integer', 5, 'Input subscription queue depth.',
              minimum=1, maximum=100, read_only=True),
    ParamSpec('agreement_max_stamp_diff', 'double', 0.2,
              "Largest stamp difference [s] between the first two sensors' latest centerlines scored on ~/agreement.",
              minimum=0.0, maximum=10.0),
    ParamSpec('marker_lifetime', 'double', 1.0,
              'Lifetime [s] of the RViz markers, so stale lines vanish; 0 keeps them forever.',
              minimum=0.0, maximum=60.0),
    ParamSpec('publish_ridge_points', 'bool', True,
              'Publish ~/<sensor>/ridge_points (the ridge_keep_percent highest points per row).'),
    ParamSpec('diagnostics_period', 'double', 1.0, 'Period [s] of /diagnostics.',
              minimum=0.05, maximum=60.0, read_only=True),
    # Detector: names and defaults of the reference node, so its YAML carries over.
    ParamSpec('forward_axis', 'string', 'y',
              'Target-frame axis pointing forward: y (Vario 700 base_link, x lateral) or x (REP-103, y lateral).',
              choices=('y', 'x'), detector=True),
    ParamSpec('x_min', 'double', -2.0, 'Grid lower bound along target-frame x [m].',
              minimum=-200.0, maximum=200.0, detector=True),
    ParamSpec('x_max', 'double', 2.0, 'Grid upper bound along target-frame x [m].',
              minimum=-200.0, maximum=200.0, detector=True),
    ParamSpec('y_min', 'double', 4.0, 'Grid lower bound along target-frame y [m].',
              minimum=-200.0, maximum=200.0, detector=True),
    ParamSpec('y_max', 'double', 10.0, 'Grid upper bound along target-frame y [m].',
              minimum=-200.0, maximum=200.0, detector=True),
    ParamSpec('x_grid_resolution', 'double', 0.40, 'Cell size along x [m].',
              minimum=0.01, maximum=50.0, detector=True),
    ParamSpec('y_grid_resolution', 'double', 1.0, 'Cell size along y [m].',
              minimum=0.01, maximum=50.0, detector=True),
    ParamSpec('height_threshold_percentile', 'double', 0.5,
              'Per row, cells higher than this percentile of the row cell heights pull the centroid.',
              minimum=0.0, maximum=1.0, detector=True),
    ParamSpec('min_points_per_cell', 'integer', 3, 'Cells with fewer points are ignored.',
              minimum=1, maximum=1_000_000, detector=True),
    ParamSpec('use_median', 'bool', False, 'Cell height is the median (true) or mean (false) of its points.',
              detector=True),
    ParamSpec('smoothing_window', 'integer', 5,
              'Moving-average window over centerline points (even values are made odd).',
              minimum=1, maximum=99, detector=True),
    ParamSpec('centerline_fit', 'string', 'quadratic',
              'How row centroids become the line: moving_average (the paper), line or quadratic '
              '(robust least squares over the rows).',
              choices=('moving_average', 'line', 'quadratic'), detector=True),
    ParamSpec('fit_residual_sigma', 'double', 0.02,
              'line/quadratic: a row residual r is kept as r^3 / (r^2 + sigma^2) [m]: noise-sized ones are '
              'smoothed away, real bends of the windrow kept; 0 is the pure fit.',
              minimum=0.0, maximum=1.0, detector=True),
    ParamSpec('shadow_point_ratio', 'double', 0.15,
              'line/quadratic: a row whose cells within 0.6 m of its centre hold, per cell, fewer than this '
              'share of the points of its cells 1.2 m or more from it (those with min_points_per_cell) lies in '
              'the shadow of a nearer, taller part of the windrow; its centroid sees only what shows past that '
              'part, so the fit gives its point (its residual is not kept). 0: off.',
              minimum=0.0, maximum=1.0, detector=True),
    ParamSpec('ground_model', 'string', 'row_line',
              'Height reference per row for LiDAR clouds (sensors not in stereo_sensors): none (raw z, the '
              "paper), row_line (a line fitted to the row's lower cells is subtracted: the ground's tilt under "
              'each row, as uneven ground has it), grid_slope (a height per row and one cross slope for the '
              'grid, the near rows weighing most) or lidar_rows (for stereo_ground_model).',
              choices=GROUND_MODELS, detector=True),
    ParamSpec('stereo_ground_model', 'string', 'lidar_rows',
              'ground_model for the clouds of stereo_sensors. Far stereo rows come out blurred (on the real '
              "ZED frame 7-10 m ahead the windrow's flanks 5-19 cm high, the ground right of it not reached "
              'within the grid), so a line per row of its own tilts. lidar_rows: grid_slope with each row '
              "tilted as the latest LiDAR cloud's ground line (stamped within 0.15 s) tilts against its mean; "
              'grid_slope while there is none.',
              choices=GROUND_MODELS, detector=True),
    ParamSpec('ridge_selection', 'string', 'nearest',
              'Cells above the threshold in a row: all pull one centroid (the paper), or nearest: each run of '
              'adjacent cells is a ridge and the one nearest the followed line is kept (neighbouring windrows).',
              choices=('nearest', 'all'), detector=True),
    ParamSpec('row_centroid', 'string', 'points',
              "How a row's ridge becomes its lateral centre: cells (the paper: cell centres weighted by cell "
              'height above the threshold) or points (its points weighted by their height above the threshold, '
              'each half-cell strip counting once, within a window symmetric about the centre: no cell '
              'quantization, and neither sampling density nor where the cells cut a flank pulls it).',
              choices=('points', 'cells'), detector=True),
    ParamSpec('edge_ground_tilt', 'bool', True,
              'row_centroid points: tilt each ridge by the ground seen just outside its two edges. Uneven '
              "ground tilts under a windrow by more than the row's ground line shows, and a section leans by "
              'about 0.8 m per unit of the tilt missed (3 % on the simulated fields: 2.4 cm). false: the '
              "row's ground line only.", detector=True),
    ParamSpec('line_window', 'double', 4.0,
              'On a grid wider than this [m], a second pass takes only the points within half of it of the '
              "first pass's line: each row's ground line, threshold and centroid then come from the ground "
              'beside the windrow, not from uneven ground metres away (a 12 m grid in one pass: lateral RMSE '
              '2.2 / 3.1 cm on the simulated scenarios, LiDAR / stereo, against 1.3 / 1.6 cm with it, as on '
              'the 4 m grid). 0: one pass over the whole grid (the paper).',
              minimum=0.0, maximum=400.0, detector=True),
    ParamSpec('min_ridge_height', 'double', 0.15,
              "A row's ridge counts only if its highest cell is this far above the row's ground line [m]; "
              'flat or stubble fields then give no line. 0: every row counts (the paper).',
              minimum=0.0, maximum=5.0, detector=True),
    ParamSpec('min_line_rows', 'integer', 2,
              'Fewer rows with a ridge than this are no windrow (a bump in the ground is not a long ridge); '
              '1: any row (the paper).', minimum=1, maximum=1000, detector=True),
    ParamSpec('ridge_keep_percent', 'double', 30.0,
              'Ridge points: the highest percent of points of the cell under each centerline point.',
              minimum=0.0, maximum=100.0, detector=True),
    # Guidance: fusion of the sensors, tracking over frames, look-ahead errors, windrow state.
    ParamSpec('lookahead_distance', 'double', 6.0,
              'Distance ahead [m] of the guidance target on the tracked line (pure pursuit look-ahead).',
              minimum=0.5, maximum=50.0, guidance=True),
    ParamSpec('row_sigma', 'double', 0.015,
              'Lateral noise [m] of one row centroid (LiDAR; stereo at 5 m; 1.2-1.4 cm measured 4-6 m ahead), '
              'for the rows of a long, high ridge; fewer points or a lower ridge raise it. Weighs the rows in '
              'fusion and tracking.',
              minimum=0.001, maximum=1.0, guidance=True),
    ParamSpec('stale_after', 'double', 0.3,
              'A sensor whose last cloud is older than this [s] (received, or stamped behind the newest) '
              'is left out of the fused line.', minimum=0.01, maximum=10.0, guidance=True),
    ParamSpec('odometry_topic', 'string', '',
              'Optional nav_msgs/Odometry (twist: forward speed, yaw rate) to predict the tracked line; '
              'empty: vehicle_speed and no turning.', read_only=True),
    ParamSpec('vehicle_speed', 'double', 2.8,
              'Forward speed [m/s] assumed without odometry (2.8 = 10 km/h), for prediction and lost_distance.',
              minimum=0.0, maximum=20.0, guidance=True),
    ParamSpec('track_offset_noise', 'double', 0.05,
              'Tracking process noise of the lateral offset [m/sqrt(s)]: how fast it may wander unseen.',
              minimum=0.0, maximum=10.0, guidance=True),
    ParamSpec('track_heading_noise', 'double', 0.03,
              'Tracking process noise of the heading [rad/sqrt(s)] (yaw not given by odometry).',
              minimum=0.0, maximum=10.0, guidance=True),
    ParamSpec('track_curvature_noise', 'double', 0.005,
              'Tracking process noise of the curvature [1/m/sqrt(s)].', minimum=0.0, maximum=10.0, guidance=True),
    ParamSpec('outlier_gate', 'double', 3.0,
              'Rows further from the predicted line than this many standard deviations are outliers, not used.',
              minimum=0.5, maximum=100.0, guidance=True),
    ParamSpec('min_rows', 'integer', 3,
              'Rows a frame must support the line with (after outliers) to count as seeing the windrow.',
              minimum=1, maximum=1000, guidance=True),
    ParamSpec('confirm_frames', 'integer', 3,
              'Consecutive frames that must see the windrow before lost becomes detected.',
              minimum=1, maximum=1000, guidance=True),
    ParamSpec('lost_distance', 'double', 1.0,
              'Travel [m] without seeing the windrow after which it is lost (end of windrow, headland).',
              minimum=0.0, maximum=100.0, guidance=True),
    ParamSpec('lost_timeout', 'double', 1.0,
              'Time [s] without seeing the windrow after which it is lost, also when standing still.',
              minimum=0.0, maximum=60.0, guidance=True),
    ParamSpec('uncertain_sigma', 'double', 0.1,
              'Look-ahead lateral standard deviation [m] above which the state is uncertain.',
              minimum=0.0, maximum=10.0, guidance=True),
)

SPECS: Mapping[str, ParamSpec] = {spec.name: spec for spec in PARAMETERS}

# The paper's method, where our defaults differ from it (README: "The paper's behaviour").
PAPER_VALUES: Mapping[str, Any] = {
    'centerline_fit': 'moving_average', 'ground_model': 'none', 'stereo_ground_model': 'none', 'ridge_selection': 'all',
    'min_ridge_height': 0.0, 'min_line_rows': 1, 'row_centroid': 'cells', 'edge_ground_tilt': False,
    'line_window': 0.0,
}
MAX_GRID_CELLS = 1_000_000


# The frames the rig's drivers stamp their clouds with (the node itself takes header.frame_id).
DEFAULT_SENSOR_FRAMES = {'ouster': 'os_sensor', 'zed': 'zed_left_camera_frame'}


def sensor_for_topic(topic: str) -> str:
    """The sensor name the node gives a default input topic; else the topic's first part."""
    for sensor, default in DEFAULT_SENSOR_TOPICS.items():
        if default == topic:
            return sensor
    return topic.strip('/').split('/')[0]


def sensor_topic_default(sensor: str) -> str:
    return DEFAULT_SENSOR_TOPICS.get(sensor, f'/{sensor}/points')


def sensor_topic_param(sensor: str) -> str:
    return f'{sensor}.input_topic'


class _Settings:
    """A frozen group of parameters from the table: each value checked against its spec."""

    def _check_each(self) -> None:
        for item in fields(self):  # type: ignore[arg-type]
            spec, value = SPECS[item.name], getattr(self, item.name)
            if spec.type == 'string_array' and isinstance(value, list):  # a ROS string array; frozen: a tuple
                value = tuple(value)
                object.__setattr__(self, item.name, value)
            _check_value(spec, value)  # a lone string is refused here

    @classmethod
    def from_values(cls, values: Mapping[str, Any]):  # noqa: ANN206 - the subclass
        """Settings from parameter values; names not in this group are ignored."""
        names = {item.name for item in fields(cls)}  # type: ignore[arg-type]
        return cls(**{k: v for k, v in values.items() if k in names})


@dataclass(frozen=True)
class DetectorSettings(_Settings):
    """Everything the detector needs, validated as a whole; build a new one to change it."""

    forward_axis: str = SPECS['forward_axis'].default
    x_min: float = SPECS['x_min'].default
    x_max: float = SPECS['x_max'].default
    y_min: float = SPECS['y_min'].default
    y_max: float = SPECS['y_max'].default
    x_grid_resolution: float = SPECS['x_grid_resolution'].default
    y_grid_resolution: float = SPECS['y_grid_resolution'].default
    height_threshold_percentile: float = SPECS['height_threshold_percentile'].default
    min_points_per_cell: int = SPECS['min_points_per_cell'].default
    use_median: bool = SPECS['use_median'].default
    smoothing_window: int = SPECS['smoothing_window'].default
    centerline_fit: str = SPECS['centerline_fit'].default
    fit_residual_sigma: float = SPECS['fit_residual_sigma'].default
    shadow_point_ratio: float = SPECS['shadow_point_ratio'].default
    ground_model: str = SPECS['ground_model'].default
    stereo_ground_model: str = SPECS['stereo_ground_model'].default
    stereo_sensors: tuple[str, ...] = tuple(SPECS['stereo_sensors'].default)
    ridge_selection: str = SPECS['ridge_selection'].default
    row_centroid: str = SPECS['row_centroid'].default
    edge_ground_tilt: bool = SPECS['edge_ground_tilt'].default
    line_window: float = SPECS['line_window'].default
    min_ridge_height: float = SPECS['min_ridge_height'].default
    min_line_rows: int = SPECS['min_line_rows'].default
    ridge_keep_percent: float = SPECS['ridge_keep_percent'].default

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
    def paper(cls, **changes: Any) -> DetectorSettings:
        """The paper's and reference node's method exactly, with ``changes``."""
        return cls(**{**PAPER_VALUES, **changes})

    def for_sensor(self, sensor: str) -> DetectorSettings:
        """The settings the clouds of ``sensor`` are detected with: for a stereo sensor,
        ground_model is stereo_ground_model."""
        return _sensor_settings(self, sensor in self.stereo_sensors)

    # The grid in (lateral, forward) terms, whichever target axis is forward.
    @property
    def lateral_min(self) -> float:
        return self.x_min if self.forward_axis == 'y' else self.y_min

    @property
    def lateral_max(self) -> float:
        return self.x_max if self.forward_axis == 'y' else self.y_max

    @property
    def lateral_resolution(self) -> float:
        return self.x_grid_resolution if self.forward_axis == 'y' else self.y_grid_resolution

    @property
    def forward_min(self) -> float:
        return self.y_min if self.forward_axis == 'y' else self.x_min

    @property
    def forward_max(self) -> float:
        return self.y_max if self.forward_axis == 'y' else self.x_max

    @property
    def forward_resolution(self) -> float:
        return self.y_grid_resolution if self.forward_axis == 'y' else self.x_grid_resolution

    @property
    def lateral_axis_index(self) -> int:
        return 0 if self.forward_axis == 'y' else 1

    @property
    def forward_axis_index(self) -> int:
        return 1 if self.forward_axis == 'y' else 0

    # The reference node sizes the grid as floor(span / resolution) + 1 cells; the last
    # cell only catches points exactly on the upper bound. Kept for identical numbers.
    @property
    def lateral_cells(self) -> int:
        return int((self.lateral_max - self.lateral_min) / self.lateral_resolution) + 1

    @property
    def forward_cells(self) -> int:
        return int((self.forward_max - self.forward_min) / self.forward_resolution) + 1

    @property
    def row_centres(self) -> np.ndarray:
        """Forward position [m] of each grid row's centre."""
        return self.forward_min + (np.arange(self.forward_cells) + 0.5) * self.forward_resolution

    @property
    def ridge_radius(self) -> float:
        return min(self.x_grid_resolution, self.y_grid_resolution) * 0.7


@functools.lru_cache(maxsize=16)
def _sensor_settings(settings: DetectorSettings, stereo: bool) -> DetectorSettings:
    # cached: the node asks per cloud, and building settings validates every field
    if not stereo or settings.stereo_ground_model == settings.ground_model:
        return settings
    return replace(settings, ground_model=settings.stereo_ground_model)


@dataclass(frozen=True)
class GuidanceSettings(_Settings):
    """Fusion, tracking, look-ahead and windrow-state parameters, validated as a whole."""

    lookahead_distance: float = SPECS['lookahead_distance'].default
    stereo_sensors: tuple[str, ...] = tuple(SPECS['stereo_sensors'].default)
    row_sigma: float = SPECS['row_sigma'].default
    stale_after: float = SPECS['stale_after'].default
    vehicle_speed: float = SPECS['vehicle_speed'].default
    track_offset_noise: float = SPECS['track_offset_noise'].default
    track_heading_noise: float = SPECS['track_heading_noise'].default
    track_curvature_noise: float = SPECS['track_curvature_noise'].default
    outlier_gate: float = SPECS['outlier_gate'].default
    min_rows: int = SPECS['min_rows'].default
    confirm_frames: int = SPECS['confirm_frames'].default
    lost_distance: float = SPECS['lost_distance'].default
    lost_timeout: float = SPECS['lost_timeout'].default
    uncertain_sigma: float = SPECS['uncertain_sigma'].default

    def __post_init__(self) -> None:
        self._check_each()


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
    spec = SPECS.get(name)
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


def params_yaml(values: Mapping[str, Any] | None = None, sensors: Iterable[str] | None = None) -> str:
    """A ROS 2 params file with ``values`` over the defaults (the form --params-file takes)."""
    merged = defaults()
    merged.update(values or {})
    sensor_list = list(sensors if sensors is not None else merged['sensors'])
    merged['sensors'] = sensor_list
    lines = [
        '# windrow_centerline node parameters (generated by windrow_centerline_params; see README).',
        f'{NODE_NAME}:',
        '  ros__parameters:',
    ]
    for spec in PARAMETERS:
        lines.append(f'    # {spec.description}')
        lines.append(f'    {spec.name}: {_yaml_scalar(merged[spec.name])}')
        if spec.name == 'sensors':
            for sensor in sensor_list:
                topic = merged.get(sensor_topic_param(sensor), sensor_topic_default(sensor))
                lines.append(f'    {sensor}:')
                lines.append(f'      input_topic: {topic}')
    return '\n'.join(lines) + '\n'


def markdown_table() -> str:
    """The README's parameter table."""
    rows = ['| parameter | type | default | range | live | description |', '|---|---|---|---|---|---|']
    for spec in PARAMETERS:
        if spec.choices:
            allowed = ' / '.join(f'`{c}`' for c in spec.choices)
        elif spec.minimum is not None and spec.type == 'integer':
            allowed = f'{int(spec.minimum)} .. {int(spec.maximum)}'
        elif spec.minimum is not None:
            allowed = f'{spec.minimum:g} .. {spec.maximum:g}'
        else:
            allowed = ''
        default = _yaml_scalar(spec.default)
        live = 'no' if spec.read_only else 'yes'
        text = spec.description.replace('<', '&lt;')  # <sensor> is not an HTML tag
        rows.append(f'| `{spec.name}` | {spec.type} | `{default}` | {allowed} | {live} | {text} |')
        if spec.name == 'sensors':
            rows.append(
                '| `<sensor>.input_topic` | string | '
                + ', '.join(f'{s}: `{t}`' for s, t in DEFAULT_SENSOR_TOPICS.items())
                + ', others: `/<sensor>/points` |  | no | PointCloud2 input topic of each sensor. |'
            )
    return '\n'.join(rows) + '\n'
