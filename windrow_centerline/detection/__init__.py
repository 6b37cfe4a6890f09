"""The windrow detector on one cloud (numpy only): height grid, ground, ridges, row centroids,
the fitted line (detector), a LiDAR ground lent to stereo clouds (lending), the paper's
agreement score between two sensors' lines.
"""
