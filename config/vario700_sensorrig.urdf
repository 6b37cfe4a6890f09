<?xml version="1.0"?>
<!--
  Sensor frames of the Leipzig Fendt 724 Vario sensor rig, written for windrow_centerline
  from the published "msa" calibration (the one the windrow paper's recordings used).
  base_link: x lateral (right), y forward, z up, ground at z = 0 (not REP-103).
  Replace it with your own rig's URDF through the urdf_file or robot_description parameter.
-->
<robot name="vario700_sensorrig_windrow">
  <link name="base_link"/>
  <link name="os_sensor"/>
  <link name="os_lidar"/>
  <link name="zed_left_camera_frame"/>

  <joint name="base_link_to_os_sensor" type="fixed">
    <parent link="base_link"/>
    <child link="os_sensor"/>
    <origin xyz="0.10 0.26 2.98" rpy="0 -0.812851 -1.570796"/>
  </joint>

  <!-- Ouster: the lidar frame sits above the sensor frame, turned by pi about z (driver convention). -->
  <joint name="os_sensor_to_os_lidar" type="fixed">
    <parent link="os_sensor"/>
    <child link="os_lidar"/>
    <origin xyz="0 0 0.038195" rpy="0 0 3.141592653589793"/>
  </joint>

  <joint name="os_sensor_to_zed_left_camera_frame" type="fixed">
    <parent link="os_sensor"/>
    <child link="zed_left_camera_frame"/>
    <origin xyz="0.166753 -0.157008 -0.192582" rpy="-0.007683 -0.361936 -3.122481"/>
  </joint>
</robot>
