# The node's parameters: one declarative table (read by params.py), grouped by what they belong to.
# Per parameter: type, default, description (one sentence with its unit, at most 160 characters),
# and the values it takes: range [minimum, maximum] or choices; applies: read_only (set at start
# only), detector / guidance (part of those settings, changeable live). The per sensor group is
# declared once per sensor as <sensor>.<name> (lidar_default: its default for a LiDAR). The grid and detector
# parameters keep the reference node's names and defaults, so its params files carry over.
input and frames:
  sensors:
    type: string_array
    default: [ouster, zed]
    description: "Sensor names; each gets <sensor>.input_topic and ~/<sensor>/... outputs."
    applies: [read_only]
  stereo_sensors:
    type: string_array
    default: [zed]
    description: "Sensors whose clouds are stereo depth (stereo_ground_model, row noise growing with range); the others are LiDARs."
    applies: [detector, guidance]
  urdf_file:
    type: string
    default: ""
    description: "URDF with the rig extrinsics; empty: the robot_description parameter, else the /robot_description topic."
    applies: [read_only]
  robot_description:
    type: string
    default: ""
    description: "URDF text (as robot_state_publisher takes it), used when urdf_file is empty."
    applies: [read_only]
  robot_description_timeout:
    type: double
    default: 5.0
    description: "Without urdf_file and robot_description: how long [s] to wait for /robot_description before the packaged rig is used."
    range: [0.0, 600.0]
    applies: [read_only]
  target_frame:
    type: string
    default: "base_link"
    description: "Vehicle frame the grid and all outputs are in."
    applies: [read_only]
  forward_axis:
    type: string
    default: "y"
    description: "Target-frame axis pointing forward: y (Vario 700 base_link, x lateral) or x (REP-103, y lateral)."
    choices: ["y", "x"]
    applies: [detector]
  qos_reliability:
    type: string
    default: "best_effort"
    description: "Input subscription reliability; drivers publish best_effort."
    choices: ["best_effort", "reliable"]
    applies: [read_only]
  qos_depth:
    type: integer
    default: 5
    description: "Input subscription queue depth."
    range: [1, 100]
    applies: [read_only]
  odometry_topic:
    type: string
    default: ""
    description: "Optional nav_msgs/Odometry (forward speed, yaw rate) to predict the tracked line; empty: vehicle_speed, no turning."
    applies: [read_only]
per sensor:
  filter:
    type: bool
    default: true
    lidar_default: false
    description: "Filter this sensor's clouds near the grid: keep full colour alpha, drop isolated points and far ones (default on for stereo_sensors only)."
    applies: [detector]
  filter_voxel:
    type: double
    default: 0.3
    description: "With filter: voxel size [m] of the isolated-point test."
    range: [0.01, 10.0]
    applies: [detector]
  filter_min_points:
    type: integer
    default: 4
    description: "With filter: points in a voxel with fewer points than this are dropped (1: none)."
    range: [1, 1000]
    applies: [detector]
  filter_max_range:
    type: double
    default: 12.0
    description: "With filter: points further than this [m] from the sensor are dropped; 0: no limit."
    range: [0.0, 1000.0]
    applies: [detector]
grid:
  x_min:
    type: double
    default: -2.0
    description: "Grid lower bound along target-frame x [m]."
    range: [-200.0, 200.0]
    applies: [detector]
  x_max:
    type: double
    default: 2.0
    description: "Grid upper bound along target-frame x [m]."
    range: [-200.0, 200.0]
    applies: [detector]
  y_min:
    type: double
    default: 4.0
    description: "Grid lower bound along target-frame y [m]."
    range: [-200.0, 200.0]
    applies: [detector]
  y_max:
    type: double
    default: 10.0
    description: "Grid upper bound along target-frame y [m]."
    range: [-200.0, 200.0]
    applies: [detector]
  x_grid_resolution:
    type: double
    default: 0.4
    description: "Cell size along x [m]."
    range: [0.01, 50.0]
    applies: [detector]
  y_grid_resolution:
    type: double
    default: 1.0
    description: "Cell size along y [m]."
    range: [0.01, 50.0]
    applies: [detector]
  min_points_per_cell:
    type: integer
    default: 3
    description: "Cells with fewer points are ignored."
    range: [1, 1000000]
    applies: [detector]
  use_median:
    type: bool
    default: false
    description: "Cell height is the median (true) or mean (false) of its points."
    applies: [detector]
  line_window:
    type: double
    default: 4.0
    description: "On a grid wider than this [m], a second pass keeps the points within half of it of the first pass's line; 0: one pass."
    range: [0.0, 400.0]
    applies: [detector]
detector:
  height_threshold_percentile:
    type: double
    default: 0.5
    description: "Per row, cells higher than this percentile of the row cell heights pull the centroid."
    range: [0.0, 1.0]
    applies: [detector]
  ground_model:
    type: string
    default: "row_line"
    description: "LiDAR height reference per row: none (raw z), row_line (a line through the row's lower cells), grid_slope (one cross slope) or lidar_rows."
    choices: ["none", "row_line", "grid_slope", "lidar_rows"]
    applies: [detector]
  stereo_ground_model:
    type: string
    default: "lidar_rows"
    description: "ground_model of stereo_sensors; lidar_rows: grid_slope tilted row by row as the latest LiDAR cloud's ground (within 0.15 s)."
    choices: ["none", "row_line", "grid_slope", "lidar_rows"]
    applies: [detector]
  min_ridge_height:
    type: double
    default: 0.15
    description: "A row's ridge counts only if its highest cell stands this far above the row's ground line [m]."
    range: [0.0, 5.0]
    applies: [detector]
  min_line_rows:
    type: integer
    default: 2
    description: "Fewer rows with a ridge than this are no windrow."
    range: [1, 1000]
    applies: [detector]
  ridge_selection:
    type: string
    default: "nearest"
    description: "Cells above the threshold: all pull one centroid, or nearest: of the ridges in a row the one nearest the followed line counts."
    choices: ["nearest", "all"]
    applies: [detector]
  row_centroid:
    type: string
    default: "points"
    description: "A row's lateral centre: cells (cell centres weighted by height above the threshold) or points (the points so weighted)."
    choices: ["points", "cells"]
    applies: [detector]
  edge_ground_tilt:
    type: bool
    default: true
    description: "With row_centroid points, tilt each ridge by the ground seen just outside its two edges."
    applies: [detector]
  centerline_fit:
    type: string
    default: "quadratic"
    description: "How row centroids become the line: moving_average, or a robust least-squares line or quadratic."
    choices: ["moving_average", "line", "quadratic"]
    applies: [detector]
  fit_residual_sigma:
    type: double
    default: 0.005
    description: "line/quadratic: a row residual r is kept as r^3 / (r^2 + s^2), s this [m] times the row's sigma / row_sigma; 0: the pure fit."
    range: [0.0, 1.0]
    applies: [detector]
  row_sigma:
    type: double
    default: 0.015
    description: "Lateral noise [m] of a row centroid of a long, high ridge (stereo: at 5 m); weighs rows in the line fit, fusion and tracking."
    range: [0.001, 1.0]
    applies: [detector, guidance]
  shadow_point_ratio:
    type: double
    default: 0.15
    description: "line/quadratic: a row whose crest cells hold under this share of its ground cells' points per cell is given by the fit; 0: off."
    range: [0.0, 1.0]
    applies: [detector]
  smoothing_window:
    type: integer
    default: 5
    description: "moving_average: window over the centerline points (even values are made odd)."
    range: [1, 99]
    applies: [detector]
  ridge_keep_percent:
    type: double
    default: 30.0
    description: "Ridge points: the highest percent of points of the cell under each centerline point."
    range: [0.0, 100.0]
    applies: [detector]
guidance:
  lookahead_distance:
    type: double
    default: 6.0
    description: "Distance ahead [m] of the guidance target on the tracked line (pure pursuit look-ahead)."
    range: [0.5, 50.0]
    applies: [guidance]
  stale_after:
    type: double
    default: 0.3
    description: "A sensor whose last cloud is older than this [s] (received, or stamped behind the newest) is left out."
    range: [0.01, 10.0]
    applies: [guidance]
  vehicle_speed:
    type: double
    default: 2.8
    description: "Forward speed [m/s] assumed without odometry, for prediction and lost_distance."
    range: [0.0, 20.0]
    applies: [guidance]
  track_offset_noise:
    type: double
    default: 0.05
    description: "Tracking process noise of the lateral offset [m/sqrt(s)]: how fast it may wander unseen."
    range: [0.0, 10.0]
    applies: [guidance]
  track_heading_noise:
    type: double
    default: 0.03
    description: "Tracking process noise of the heading [rad/sqrt(s)] (yaw not given by odometry)."
    range: [0.0, 10.0]
    applies: [guidance]
  track_curvature_noise:
    type: double
    default: 0.005
    description: "Tracking process noise of the curvature [1/m/sqrt(s)]."
    range: [0.0, 10.0]
    applies: [guidance]
  outlier_gate:
    type: double
    default: 3.0
    description: "Rows further from the predicted line than this many standard deviations are outliers, not used."
    range: [0.5, 100.0]
    applies: [guidance]
  min_rows:
    type: integer
    default: 3
    description: "Rows a frame must support the line with (after outliers) to count as seeing the windrow."
    range: [1, 1000]
    applies: [guidance]
  confirm_frames:
    type: integer
    default: 3
    description: "Consecutive frames that must see the windrow before lost becomes detected."
    range: [1, 1000]
    applies: [guidance]
  lost_distance:
    type: double
    default: 1.0
    description: "Travel [m] without seeing the windrow after which it is lost (end of windrow, headland)."
    range: [0.0, 100.0]
    applies: [guidance]
  lost_timeout:
    type: double
    default: 1.0
    description: "Time [s] without seeing the windrow after which it is lost, also when standing still."
    range: [0.0, 60.0]
    applies: [guidance]
  follow:
    type: string
    default: "nearest"
    description: "Which windrow to take when one is found: nearest, or the one ahead or on the left / right; set (or ~/select) to left / right: switch to that neighbour."
    choices: ["nearest", "left", "right"]
    applies: [guidance]
  uncertain_sigma:
    type: double
    default: 0.1
    description: "Look-ahead lateral standard deviation [m] above which the state is uncertain."
    range: [0.0, 10.0]
    applies: [guidance]
steering:
  steering_law:
    type: string
    default: "vehicle"
    description: "How ~/cmd_vel steers: vehicle (onto the windrow under the tractor, seen ahead and kept by odometry) or pure_pursuit (to the look-ahead target)."
    choices: ["vehicle", "pure_pursuit"]
    applies: [guidance]
  steering_lag:
    type: double
    default: 0.25
    description: "The steering actuator's lag [s]: the vehicle law steers for where the tractor is this much later."
    range: [0.0, 2.0]
    applies: [guidance]
  steering_distance:
    type: double
    default: 2.0
    description: "Travel [m] over which the vehicle law closes an offset, about a fifth of the distance to settle (shorter: firmer)."
    range: [0.5, 50.0]
    applies: [guidance]
  max_curvature:
    type: double
    default: 0.2
    description: "Largest curvature [1/m] ~/cmd_vel commands, either way (0.2: a 5 m turning radius)."
    range: [0.001, 2.0]
    applies: [guidance]
  max_curvature_rate:
    type: double
    default: 0.15
    description: "Largest change of the commanded curvature [1/m per s of stamps] (0.15: 25 deg/s of wheel angle on a 2.9 m wheelbase)."
    range: [0.001, 10.0]
    applies: [guidance]
  min_steering_speed:
    type: double
    default: 0.3
    description: "Below this forward speed [m/s] no steering command is sent."
    range: [0.0, 20.0]
    applies: [guidance]
  max_steering_speed:
    type: double
    default: 6.0
    description: "Above this forward speed [m/s] no steering command is sent (6: 21.6 km/h)."
    range: [0.1, 30.0]
    applies: [guidance]
  odometry_timeout:
    type: double
    default: 0.5
    description: "Odometry older than this [s, ROS clock] is stale: not used to predict, and with odometry_topic set no command is sent."
    range: [0.01, 10.0]
    applies: [guidance]
outputs:
  publish_ridge_points:
    type: bool
    default: true
    description: "Publish ~/<sensor>/ridge_points (the ridge_keep_percent highest points per row)."
  marker_lifetime:
    type: double
    default: 1.0
    description: "Lifetime [s] of the RViz markers, so stale lines vanish; 0 keeps them forever."
    range: [0.0, 60.0]
  agreement_max_stamp_diff:
    type: double
    default: 0.2
    description: "Largest stamp difference [s] between the first two sensors' latest centerlines scored on ~/agreement."
    range: [0.0, 10.0]
  diagnostics_period:
    type: double
    default: 1.0
    description: "Period [s] of /diagnostics."
    range: [0.05, 60.0]
    applies: [read_only]
  mount_check_period:
    type: double
    default: 1.0
    description: "How often [s of stamps] each stereo sensor's ground is compared with a LiDAR's of the same moment (the mount check); 0: off."
    range: [0.0, 3600.0]
  mount_check_pairs:
    type: integer
    default: 30
    description: "Frame pairs the mount check's offsets are the median of."
    range: [1, 10000]
  mount_warn_height:
    type: double
    default: 0.05
    description: "Stereo ground height off the LiDAR's [m] above which the mount check warns."
    range: [0.0, 10.0]
  mount_warn_angle:
    type: double
    default: 0.01
    description: "Stereo ground pitch or roll off the LiDAR's [rad] above which the mount check warns (0.01: 0.57 deg)."
    range: [0.0, 1.0]
reference node:
  input_topic:
    type: string
    default: ""
    description: "Set: the reference node's one-sensor mode on this PointCloud2 topic (the sensor: sensors if it names one, else the namespace); empty: off."
    applies: [read_only]
  output_centerline_topic:
    type: string
    default: "windrow_centerline"
    description: "With input_topic: the reference's geometry_msgs/PoseArray centerline (identity orientations, reliable, depth 10)."
    applies: [read_only]
  output_ridge_points_topic:
    type: string
    default: "ridge_points"
    description: "With input_topic: the reference's ridge points PointCloud2 (sensor-data QoS, not sent when empty)."
    applies: [read_only]
  output_markers_topic:
    type: string
    default: "windrow_markers"
    description: "With input_topic: the reference's MarkerArray (a line strip and a sphere list of the centerline)."
    applies: [read_only]
  grid_resolution:
    type: double
    default: 0.1
    description: "Accepted for the reference's launch and params files; unused there and here (cells are x_grid_resolution by y_grid_resolution)."
    range: [0.0, 1000.0]
    applies: [read_only]
