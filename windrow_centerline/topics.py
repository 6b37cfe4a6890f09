"""Every topic name the package reads, writes or records, in one place.

The node's outputs are relative to its name (``~/...``); ``of_node`` gives the absolute name a
subscriber, a recorder or a results bag uses.
"""

from __future__ import annotations

NODE_NAME = 'windrow_centerline'

# Default input topics of the sensors the rig carries; any other sensor name gets /<name>/points.
DEFAULT_SENSOR_TOPICS = {
    'ouster': '/ouster/points',
    'zed': '/zed/zed_node/point_cloud/cloud_registered',
}
OUSTER_TOPIC = DEFAULT_SENSOR_TOPICS['ouster']
ZED_TOPIC = DEFAULT_SENSOR_TOPICS['zed']

# The rig, latched, as robot_state_publisher and the dataset's bags carry it.
ROBOT_DESCRIPTION = '/robot_description'
TF_STATIC = '/tf_static'
STATIC_TOPICS = (ROBOT_DESCRIPTION, TF_STATIC)
CLOCK = '/clock'  # the replay's recording time, for use_sim_time

# The simulator's ground truth in the bag slices: one Path per cloud, stamped like that cloud.
TRUTH = '/ground_truth/centerline'
TRUTH_EDGES = ('/ground_truth/left_edge', '/ground_truth/right_edge')
TRUTH_POSE = '/ground_truth/odom'  # the simulated drives' true base_link pose (nav_msgs/Odometry)

# The simulated drives' GNSS/INS, on the topics the Novatel OEM7 driver publishes.
GNSS_ODOMETRY = '/novatel/oem7/odom'
GNSS_FIX = '/novatel/oem7/fix'
GNSS_IMU = '/novatel/oem7/imu/data'

# The node's outputs (relative to its name).
MARKERS = '~/markers'
FUSED = '~/fused/centerline'
TRACKED = '~/tracked/centerline'
GUIDANCE = '~/guidance'
LATERAL_ERROR = '~/lateral_error'
HEADING_ERROR = '~/heading_error'
CURVATURE = '~/curvature'
STATE = '~/state'
# The steering command (geometry_msgs/TwistStamped), the engage service (std_srvs/SetBool) and the
# steering's status (latched String: commanding / holding / disengaged, and why).
CMD_VEL = '~/cmd_vel'
ENGAGE = '~/engage'
STEERING_STATE = '~/steering_state'
SELECT = '~/select'  # input: std_msgs/String nearest / left / right, a switch of windrow
AGREEMENT = '~/agreement'
DIAGNOSTICS = '/diagnostics'


# The reference C++ node (Gunreben et al.): run once per sensor in /ouster and /zed, its outputs
# relative to that namespace (the defaults of the output_*_topic parameters); its agreement
# analyzer listens on these two.
REFERENCE_NODE_NAME = 'windrow_centerline_centroid_node'
REFERENCE_ANALYZER_TOPICS = {'ouster': '/ouster/windrow_centerline', 'zed': '/zed/windrow_centerline'}


def reference_node_keys() -> tuple[str, ...]:
    """The keys a params file written for the reference node gives its section."""
    return (REFERENCE_NODE_NAME, f'/**/{REFERENCE_NODE_NAME}',
            *(f'/{sensor}/{REFERENCE_NODE_NAME}' for sensor in REFERENCE_ANALYZER_TOPICS))


def sensor_for_namespace(namespace: str, topic: str) -> str:
    """The sensor a one-sensor node is named after: its namespace's last part ('/ouster' ->
    'ouster'); at the root, the one its input topic names."""
    last = namespace.rstrip('/').rsplit('/', 1)[-1]
    return last or sensor_for_topic(topic)


def centerline(sensor: str) -> str:
    """The node's centerline Path of one sensor."""
    return f'~/{sensor}/centerline'


def row_sigma(sensor: str) -> str:
    """The lateral standard deviation [m] of each pose of that sensor's centerline, in its order."""
    return f'~/{sensor}/row_sigma'


def ridge_points(sensor: str) -> str:
    """The node's ridge points of one sensor."""
    return f'~/{sensor}/ridge_points'


def of_node(topic: str, node_name: str = NODE_NAME) -> str:
    """The absolute name of one of the node's topics (``~/x`` -> ``/<node_name>/x``)."""
    return f'/{node_name}/{topic[2:]}' if topic.startswith('~/') else topic


def sensor_for_topic(topic: str) -> str:
    """The sensor name the node gives a default input topic; else the topic's first part."""
    for sensor, default in DEFAULT_SENSOR_TOPICS.items():
        if default == topic:
            return sensor
    return topic.strip('/').split('/')[0]


def sensor_topic_default(sensor: str) -> str:
    """The input topic a sensor listens on unless ``<sensor>.input_topic`` says otherwise."""
    return DEFAULT_SENSOR_TOPICS.get(sensor, f'/{sensor}/points')
