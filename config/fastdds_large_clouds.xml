<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for full-size point clouds (Ouster OS0-128 about 6 MB, ZED2i about 4 MB).
  With Fast DDS defaults, best-effort clouds of 1 MB and more are lost between processes.
  This profile carries them over a 64 MB shared-memory segment, with UDP kept for discovery and
  small messages, on loopback only.

  Use it in every process of the pipeline (driver, node, bag replay, rviz):
    export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/windrow_centerline/config/fastdds_large_clouds.xml
  (the PyPI Jazzy wheels read FASTRTPS_DEFAULT_PROFILES_FILE; FASTDDS_DEFAULT_PROFILES_FILE was
  ignored by them).
  For nodes on other machines, remove the interfaceWhiteList (or add that machine's interface).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>windrow_shm</transport_id>
      <type>SHM</type>
      <segment_size>67108864</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>windrow_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="windrow_centerline_large_clouds" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>windrow_shm</transport_id>
        <transport_id>windrow_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
