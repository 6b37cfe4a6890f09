"""The windrow_centerline node with its params file and the rig, on the tractor.

  ros2 launch windrow_centerline windrow_centerline.launch.py urdf_file:=/path/to/rig.urdf
      [params_file:=...] [robot_description:=<URDF text>] [robot_state_publisher:=true] [rviz:=true]
      [cmd_vel:=/ackermann_steering_controller/reference]

The Fast DDS profile for large clouds is set for the processes this file starts; the driver and
any other process on the clouds' path need it too (README). The XML twin: windrow_centerline.launch.xml.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable, Shutdown
from launch.conditions import IfCondition
from launch.substitutions import Command, LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'windrow_centerline'


def generate_launch_description() -> LaunchDescription:
    share = FindPackageShare(PACKAGE)
    params_file = LaunchConfiguration('params_file')
    urdf_file = LaunchConfiguration('urdf_file')
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=PathJoinSubstitution([share, 'config', 'windrow_centerline.yaml']),
                              description='the node parameters (ROS params file)'),
        DeclareLaunchArgument('urdf_file', default_value='',
                              description='URDF of the rig; empty: robot_description, else the packaged rig'),
        DeclareLaunchArgument('robot_description', default_value='',
                              description='URDF text, used when urdf_file is empty'),
        DeclareLaunchArgument('robot_state_publisher', default_value='false',
                              description='also publish the rig of urdf_file (robot_state_publisher, /tf_static)'),
        DeclareLaunchArgument('cmd_vel', default_value='/windrow_centerline/cmd_vel',
                              description="where the steering command goes (the tractor controller's TwistStamped input)"),
        DeclareLaunchArgument('rviz', default_value='false', description='also start RViz2 with the shipped view'),
        SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE',
                               PathJoinSubstitution([share, 'config', 'fastdds_large_clouds.xml'])),
        SetEnvironmentVariable('OPENBLAS_NUM_THREADS', '1'),  # the core's products are too small to share
        # the launch ends when the node does (a wrong urdf_file, say): nothing runs on without it
        Node(package=PACKAGE, executable='windrow_centerline_node', name='windrow_centerline', output='screen',
             parameters=[params_file, {'urdf_file': urdf_file,
                                       'robot_description': LaunchConfiguration('robot_description')}],
             remappings=[('~/cmd_vel', LaunchConfiguration('cmd_vel'))], on_exit=Shutdown()),
        Node(package='robot_state_publisher', executable='robot_state_publisher', output='screen',
             parameters=[{'robot_description': Command(['cat ', urdf_file])}],
             condition=IfCondition(LaunchConfiguration('robot_state_publisher'))),
        Node(package='rviz2', executable='rviz2', output='screen',
             arguments=['-d', PathJoinSubstitution([share, 'config', 'windrow_centerline.rviz'])],
             condition=IfCondition(LaunchConfiguration('rviz'))),
    ])
