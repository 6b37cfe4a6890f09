"""A field simulator with ground truth: windrows on rough sloped ground, a tractor driving along,
and the Ouster OS0-128 and ZED2i seen by ray casting from their URDF poses (numpy, seeded).

World frame: X across the field (east), Y along it (north), Z up; the vehicle frame is the rig's
base_link (x lateral to the right, y forward, z up).
"""
