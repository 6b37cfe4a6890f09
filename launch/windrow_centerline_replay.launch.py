"""The node and a bag replayed through it, with the HIL report (latency, drops, node time).

  ros2 launch windrow_centerline windrow_centerline_replay.launch.py bag:=/path/to/bag
      [urdf_file:=/path/to/rig.urdf] [rate:=1.0] [report:=hil.json]
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess, SetEnvironmentVariable, TimerAction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'windrow_centerline'


def generate_launch_description() -> LaunchDescription:
    share = FindPackageShare(PACKAGE)
    replay = ExecuteProcess(
        cmd=['ros2', 'run', PACKAGE, 'windrow_centerline_replay', LaunchConfiguration('bag'), '--hil',
             '--rate', LaunchConfiguration('rate'), '--json', LaunchConfiguration('report'), '--no-progress'],
        output='screen')
    return LaunchDescription([
        DeclareLaunchArgument('bag', description='the rosbag2 folder to replay'),
        DeclareLaunchArgument('urdf_file', default_value='', description='URDF of the rig; empty: the packaged one'),
        DeclareLaunchArgument('params_file', default_value=PathJoinSubstitution([share, 'config', 'windrow_centerline.yaml']),
                              description='the node parameters (ROS params file)'),
        DeclareLaunchArgument('rate', default_value='1.0', description='replay speed factor; 0: as fast as the node keeps up'),
        DeclareLaunchArgument('report', default_value='hil.json', description='the HIL report (JSON)'),
        SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE',
                               PathJoinSubstitution([share, 'config', 'fastdds_large_clouds.xml'])),
        Node(package=PACKAGE, executable='windrow_centerline_node', name='windrow_centerline', output='screen',
             parameters=[LaunchConfiguration('params_file'), {'urdf_file': LaunchConfiguration('urdf_file')}]),
        TimerAction(period=3.0, actions=[replay]),  # once the node has subscribed
    ])
