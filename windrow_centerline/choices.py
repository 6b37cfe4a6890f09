"""The choices of the parameter table's string parameters, named in code (no rclpy).

Each enum's values are the ``choices`` of its parameter in ``parameters.yaml`` (a test holds them
equal). Members are their strings: a settings field read from ROS compares equal to its member,
and a member prints, formats and serialises as its text.
"""

from __future__ import annotations

import enum


class Choice(str, enum.Enum):
    """A member that is its text (``str(GroundModel.NONE) == 'none'`` on every Python)."""

    def __str__(self) -> str:
        return str(self.value)


class GroundModel(Choice):
    NONE = 'none'
    ROW_LINE = 'row_line'
    GRID_SLOPE = 'grid_slope'
    LIDAR_ROWS = 'lidar_rows'


class RidgeSelection(Choice):
    NEAREST = 'nearest'
    ALL = 'all'


class RowCentroid(Choice):
    POINTS = 'points'
    CELLS = 'cells'


class CenterlineFit(Choice):
    MOVING_AVERAGE = 'moving_average'
    LINE = 'line'
    QUADRATIC = 'quadratic'


class Side(Choice):
    """Which windrow ``follow`` takes, and where ~/select moves."""

    NEAREST = 'nearest'
    LEFT = 'left'
    RIGHT = 'right'


class SteeringLaw(Choice):
    VEHICLE = 'vehicle'
    PURE_PURSUIT = 'pure_pursuit'


class QosReliability(Choice):
    BEST_EFFORT = 'best_effort'
    RELIABLE = 'reliable'


class ForwardAxis(Choice):
    Y = 'y'
    X = 'x'


# parameter -> the enum of its choices (the per sensor parameters have none)
PARAMETER_CHOICES: dict[str, type[Choice]] = {
    'forward_axis': ForwardAxis, 'qos_reliability': QosReliability, 'ground_model': GroundModel,
    'stereo_ground_model': GroundModel, 'ridge_selection': RidgeSelection, 'row_centroid': RowCentroid,
    'centerline_fit': CenterlineFit, 'follow': Side, 'steering_law': SteeringLaw,
}
