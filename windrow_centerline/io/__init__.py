"""Reading and writing what the sensors and the rig give: PointCloud2 (cloud, cdr), PCD files,
URDF extrinsics, bags (bagread, bagwrite, with rosbags), result files (files).

Importing ``io.cloud``, ``io.cdr``, ``io.pcd`` or ``io.urdf`` pulls in numpy only; the bag modules
need rosbags.
"""
