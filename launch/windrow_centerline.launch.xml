<!-- The windrow_centerline node with its params file and the rig, on the tractor: the XML twin of
     windrow_centerline.launch.py (without the optional robot_state_publisher and RViz).

  ros2 launch windrow_centerline windrow_centerline.launch.xml urdf_file:=/path/to/rig.urdf [params_file:=...]
      [cmd_vel:=/ackermann_steering_controller/reference]

The Fast DDS profile for large clouds is set for the node; the driver and any other process on the
clouds' path need it too (README). The launch ends when the node does (a wrong urdf_file, say). -->
<launch>
  <arg name="params_file" default="$(find-pkg-share windrow_centerline)/config/windrow_centerline.yaml"
       description="the node parameters (ROS params file)"/>
  <arg name="urdf_file" default="" description="URDF of the rig; empty: robot_description, else the packaged rig"/>
  <arg name="robot_description" default="" description="URDF text, used when urdf_file is empty"/>
  <arg name="cmd_vel" default="/windrow_centerline/cmd_vel"
       description="where the steering command goes (the tractor controller's TwistStamped input)"/>
  <set_env name="FASTRTPS_DEFAULT_PROFILES_FILE"
           value="$(find-pkg-share windrow_centerline)/config/fastdds_large_clouds.xml"/>
  <set_env name="OPENBLAS_NUM_THREADS" value="1"/>
  <node pkg="windrow_centerline" exec="windrow_centerline_node" name="windrow_centerline" output="screen"
        on_exit="shutdown">
    <param from="$(var params_file)"/>
    <param name="urdf_file" value="$(var urdf_file)"/>
    <param name="robot_description" value="$(var robot_description)"/>
    <remap from="~/cmd_vel" to="$(var cmd_vel)"/>
  </node>
</launch>
