"""From per-sensor centerlines to what a steering controller follows (numpy only): fusion,
tracking, the windrow state (follower), and the per-cloud pipeline every caller runs.
"""
