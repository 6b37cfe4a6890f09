"""Windrow centerline detection from a tractor's LiDAR and stereo point clouds, for ROS 2.

Layers, each importing only those above it in this list:

- the foundation: ``errors``, ``geometry`` (rigid transforms), ``params`` (the one parameter
  table and the frozen settings), ``resources`` (packaged files), ``topics`` (topic names);
- ``io``: PointCloud2, PCD, URDF, bags, result files;
- ``detection``: one cloud to one centerline (numpy only);
- ``guidance``: centerlines to what a controller follows, and the per-cloud pipeline;
- ``sim``: the field simulator with ground truth, bag slices;
- ``evaluation``: metrics, offline evaluation of bags and scenarios, HIL figures, plots;
- ``ros``: the node, message builders, replay, DDS settings;
- ``cli``: the console scripts.
"""

__version__ = '0.1.0'
