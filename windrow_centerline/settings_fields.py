# Generated from parameters.yaml by `make params` (windrow_centerline_params --format settings).
# Do not edit: change the table, then regenerate; a test fails while this file is stale.
"""The typed fields of the settings classes (settings.py adds their checks), one per parameter."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class DetectorFields:
    """The detector parameters of the table (parameters.yaml), with their defaults."""

    stereo_sensors: tuple[str, ...] = ('zed',)
    """Sensors whose clouds are stereo depth (stereo_ground_model, row noise growing with range); the others are
    LiDARs."""
    forward_axis: str = 'y'
    """Target-frame axis pointing forward: y (Vario 700 base_link, x lateral) or x (REP-103, y lateral). One of: y,
    x."""
    x_min: float = -2.0
    """Grid lower bound along target-frame x [m]."""
    x_max: float = 2.0
    """Grid upper bound along target-frame x [m]."""
    y_min: float = 4.0
    """Grid lower bound along target-frame y [m]."""
    y_max: float = 10.0
    """Grid upper bound along target-frame y [m]."""
    x_grid_resolution: float = 0.4
    """Cell size along x [m]."""
    y_grid_resolution: float = 1.0
    """Cell size along y [m]."""
    min_points_per_cell: int = 3
    """Cells with fewer points are ignored."""
    use_median: bool = False
    """Cell height is the median (true) or mean (false) of its points."""
    line_window: float = 4.0
    """On a grid wider than this [m], a second pass keeps the points within half of it of the first pass's line; 0:
    one pass."""
    height_threshold_percentile: float = 0.5
    """Per row, cells higher than this percentile of the row cell heights pull the centroid."""
    ground_model: str = 'row_line'
    """LiDAR height reference per row: none (raw z), row_line (a line through the row's lower cells), grid_slope
    (one cross slope) or lidar_rows. One of: none, row_line, grid_slope, lidar_rows."""
    stereo_ground_model: str = 'lidar_rows'
    """ground_model of stereo_sensors; lidar_rows: grid_slope tilted row by row as the latest LiDAR cloud's ground
    (within 0.15 s). One of: none, row_line, grid_slope, lidar_rows."""
    min_ridge_height: float = 0.15
    """A row's ridge counts only if its highest cell stands this far above the row's ground line [m]."""
    min_line_rows: int = 2
    """Fewer rows with a ridge than this are no windrow."""
    ridge_selection: str = 'nearest'
    """Cells above the threshold: all pull one centroid, or nearest: of the ridges in a row the one nearest the
    followed line counts. One of: nearest, all."""
    row_centroid: str = 'points'
    """A row's lateral centre: cells (cell centres weighted by height above the threshold) or points (the points so
    weighted). One of: points, cells."""
    edge_ground_tilt: bool = True
    """With row_centroid points, tilt each ridge by the ground seen just outside its two edges."""
    centerline_fit: str = 'quadratic'
    """How row centroids become the line: moving_average, or a robust least-squares line or quadratic. One of:
    moving_average, line, quadratic."""
    fit_residual_sigma: float = 0.005
    """line/quadratic: a row residual r is kept as r^3 / (r^2 + s^2), s this [m] times the row's sigma / row_sigma;
    0: the pure fit."""
    row_sigma: float = 0.015
    """Lateral noise [m] of a row centroid of a long, high ridge (stereo: at 5 m); weighs rows in the line fit,
    fusion and tracking."""
    shadow_point_ratio: float = 0.15
    """line/quadratic: a row whose crest cells hold under this share of its ground cells' points per cell is given
    by the fit; 0: off."""
    smoothing_window: int = 5
    """moving_average: window over the centerline points (even values are made odd)."""
    ridge_keep_percent: float = 30.0
    """Ridge points: the highest percent of points of the cell under each centerline point."""


@dataclass(frozen=True)
class GuidanceFields:
    """The guidance parameters of the table (parameters.yaml), with their defaults."""

    stereo_sensors: tuple[str, ...] = ('zed',)
    """Sensors whose clouds are stereo depth (stereo_ground_model, row noise growing with range); the others are
    LiDARs."""
    row_sigma: float = 0.015
    """Lateral noise [m] of a row centroid of a long, high ridge (stereo: at 5 m); weighs rows in the line fit,
    fusion and tracking."""
    lookahead_distance: float = 6.0
    """Distance ahead [m] of the guidance target on the tracked line (pure pursuit look-ahead)."""
    stale_after: float = 0.3
    """A sensor whose last cloud is older than this [s] (received, or stamped behind the newest) is left out."""
    vehicle_speed: float = 2.8
    """Forward speed [m/s] assumed without odometry, for prediction and lost_distance."""
    track_offset_noise: float = 0.05
    """Tracking process noise of the lateral offset [m/sqrt(s)]: how fast it may wander unseen."""
    track_heading_noise: float = 0.03
    """Tracking process noise of the heading [rad/sqrt(s)] (yaw not given by odometry)."""
    track_curvature_noise: float = 0.005
    """Tracking process noise of the curvature [1/m/sqrt(s)]."""
    outlier_gate: float = 3.0
    """Rows further from the predicted line than this many standard deviations are outliers, not used."""
    min_rows: int = 3
    """Rows a frame must support the line with (after outliers) to count as seeing the windrow."""
    confirm_frames: int = 3
    """Consecutive frames that must see the windrow before lost becomes detected."""
    lost_distance: float = 1.0
    """Travel [m] without seeing the windrow after which it is lost (end of windrow, headland)."""
    lost_timeout: float = 1.0
    """Time [s] without seeing the windrow after which it is lost, also when standing still."""
    follow: str = 'nearest'
    """Which windrow to take when one is found: nearest, or the one ahead or on the left / right; set (or ~/select)
    to left / right: switch to that neighbour. One of: nearest, left, right."""
    uncertain_sigma: float = 0.1
    """Look-ahead lateral standard deviation [m] above which the state is uncertain."""
    steering_law: str = 'vehicle'
    """How ~/cmd_vel steers: vehicle (onto the windrow under the tractor, seen ahead and kept by odometry) or
    pure_pursuit (to the look-ahead target). One of: vehicle, pure_pursuit."""
    steering_lag: float = 0.25
    """The steering actuator's lag [s]: the vehicle law steers for where the tractor is this much later."""
    steering_distance: float = 2.0
    """Travel [m] over which the vehicle law closes an offset, about a fifth of the distance to settle (shorter:
    firmer)."""
    max_curvature: float = 0.2
    """Largest curvature [1/m] ~/cmd_vel commands, either way (0.2: a 5 m turning radius)."""
    max_curvature_rate: float = 0.15
    """Largest change of the commanded curvature [1/m per s of stamps] (0.15: 25 deg/s of wheel angle on a 2.9 m
    wheelbase)."""
    min_steering_speed: float = 0.3
    """Below this forward speed [m/s] no steering command is sent."""
    max_steering_speed: float = 6.0
    """Above this forward speed [m/s] no steering command is sent (6: 21.6 km/h)."""
    odometry_timeout: float = 0.5
    """Odometry older than this [s, ROS clock] is stale: not used to predict, and with odometry_topic set no command
    is sent."""
