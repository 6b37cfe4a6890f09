"""Windrow centerline detection from onboard 3D sensors.

The modules directly in this package are the pure numpy core (no rclpy):
``cloud`` (PointCloud2 decoding and encoding), ``pcd`` (PCD files), ``urdf``
(static extrinsics), ``params`` (the one parameter table and the frozen
settings), ``detector`` (one cloud through the detector: ridges per row, ridge
points) with the stages it runs (``grid``, ``ground``, ``centroid``, ``fit``) and the
``centerline`` it gives, and ``agreement`` (the paper's inter-sensor score). ``ros`` holds the thin
ROS 2 glue: node, message builders and command-line tools.
"""

__version__ = '0.1.0'
