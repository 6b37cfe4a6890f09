"""The frozen settings the detector and the guidance run with: their fields are the parameter
table's (settings_fields.py, generated), their checks and derived figures are here. Build a new
one to change them; each is validated whole when built."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
import functools
from typing import Any, Mapping

import numpy as np

from windrow_centerline.choices import ForwardAxis
from windrow_centerline.errors import SettingsError
from windrow_centerline.params import (
    MAX_GRID_CELLS,
    PAPER_SENSOR_VALUES,
    PAPER_VALUES,
    SPECS,
    CloudFilter,
    check_value,
    sensor_spec,
)
from windrow_centerline.settings_fields import DetectorFields, GuidanceFields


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
            check_value(spec, value)  # a lone string is refused here

    @classmethod
    def from_values(cls, values: Mapping[str, Any]):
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
        on_x = self.lateral == (settings.forward_axis == ForwardAxis.Y)
        value = getattr(settings, ('x_' if on_x else 'y_') + self.figure)
        settings.__dict__[self.name] = value  # kept: the detector asks dozens of times per cloud
        return value


@dataclass(frozen=True)
class DetectorSettings(DetectorFields, _Settings):
    """Everything the detector needs, validated as a whole; build a new one to change it. Its
    parameters' fields come from the table (settings_fields.py); these are not parameters:"""

    filters: tuple[tuple[str, CloudFilter], ...] = ()
    """The sensors' filters that <sensor>.filter* give, as (sensor, CloudFilter) pairs."""
    stereo: bool = False
    """Set by for_sensor: the sensor is stereo (stereo_sensors)."""
    cloud_filter: CloudFilter | None = None
    """Set by for_sensor: the sensor's filter; None: off."""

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
        names = {item.name for item in fields(cls)} & set(SPECS)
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
        return 0 if self.forward_axis == ForwardAxis.Y else 1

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


def _read_only(values: np.ndarray) -> np.ndarray:
    values.setflags(write=False)
    return values


@functools.lru_cache(maxsize=1024)
def _sensor_settings(settings: DetectorSettings, sensor: str) -> DetectorSettings:
    # cached: the node asks per cloud, and building settings validates every field
    stereo = sensor in settings.stereo_sensors
    ground_model = settings.stereo_ground_model if stereo else settings.ground_model
    given = settings.filter_of(sensor)
    cloud_filter = given if given.enabled else None
    if (stereo, ground_model, cloud_filter) == (settings.stereo, settings.ground_model, settings.cloud_filter):
        return settings
    return replace(settings, ground_model=ground_model, stereo=stereo, cloud_filter=cloud_filter)


@dataclass(frozen=True)
class GuidanceSettings(GuidanceFields, _Settings):
    """Fusion, tracking, look-ahead, windrow-state and steering parameters, validated as a whole."""

    def __post_init__(self) -> None:
        self._check_each()
        if self.min_steering_speed >= self.max_steering_speed:
            msg = (f'min_steering_speed ({self.min_steering_speed}) must be less than max_steering_speed '
                   f'({self.max_steering_speed})')
            raise SettingsError(msg)
