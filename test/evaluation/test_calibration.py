"""windrow_centerline_calibrate: the stereo camera's mount corrected against the LiDAR, on
simulated drives with the camera mounted off by known amounts, on the real frame pair from each
of its URDFs, and as a user runs the command on a bag.

Tolerances, derived: roll, pitch and height come from the two ground planes (thousands of points
4-10 m ahead, 1-3 cm of noise and stubble): 0.1 deg and 1 cm. Yaw and lateral come from the two
centerlines' rows 4.5-9.5 m ahead, which carry each sensor's own row errors (the ZED's RMSE about
1.3 cm, partly a slow bias along the windrow that the frames of one drive share): 1 cm across the
5 m of rows is 0.11 deg of yaw, so 0.2 deg; the rows pin the lateral where they are (1 cm at the
look-ahead), the lateral at the camera, 7 m behind their middle, to 0.2 deg x 7 m + 0.5 cm = 3 cm.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from windrow_centerline.detection.mount_correction import MountCorrection
from windrow_centerline.errors import CalibrationError
from windrow_centerline.evaluation.calibration import calibrate, total_correction
from windrow_centerline.io.bagread import BagCloud
from windrow_centerline.io.cloud import alpha_view, xyz_view
from windrow_centerline.io.pcd import read_pcd
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.render import Renderer, frame_schedule
from windrow_centerline.sim.scenarios import build
from windrow_centerline.sim.sensors import OusterModel, ZedModel

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_calibration')

SETTINGS = DetectorSettings()
AXES = (SETTINGS.lateral_axis_index, SETTINGS.forward_axis_index)
FRAMES = {'ouster': 'os_sensor', 'zed': 'zed_left_camera_frame'}
ANGLE_TOLERANCE = {'roll': math.radians(0.1), 'pitch': math.radians(0.1), 'yaw': math.radians(0.2)}
HEIGHT_TOLERANCE, LATERAL_TOLERANCE, LATERAL_AT_CAMERA_TOLERANCE = 0.01, 0.01, 0.03
LOOKAHEAD = 6.0


def drive_clouds(zed: ZedModel) -> list[BagCloud]:
    """12 frame pairs over 6 s of the straight scenario, both sensors mounted as the packaged rig says."""
    tree = load_urdf(config_file(DEFAULT_URDF))
    renderer = Renderer(build('straight', 6.0, 3), {'ouster': OusterModel(columns=512), 'zed': zed}, tree)
    rng = np.random.default_rng(0)
    clouds = []
    for scheduled in frame_schedule(6.0, {'ouster': 2.0, 'zed': 2.0}):
        frame = renderer.render(scheduled.sensor, scheduled.time, rng)
        clouds.append(BagCloud(topic=scheduled.sensor, sensor=scheduled.sensor, stamp=frame.time, recorded_ns=int(frame.time * 1e9),
                               points=np.array(xyz_view(frame.layout, frame.data)), mount=frame.mount, truth=None, raw=b'',
                               alpha=alpha_view(frame.layout, frame.data), frame_id=FRAMES[scheduled.sensor]))
    return clouds


@pytest.fixture(scope='module')
def drive():
    return drive_clouds(ZedModel())


def with_stereo_mount(clouds: list[BagCloud], mount) -> list[BagCloud]:
    """The clouds as a rig URDF with this stereo mount would read them."""
    return [c if c.sensor != 'zed' else BagCloud(topic=c.topic, sensor=c.sensor, stamp=c.stamp,
                                                 recorded_ns=c.recorded_ns, points=c.points, mount=mount, truth=None,
                                                 raw=b'',
                                                 alpha=c.alpha, frame_id=c.frame_id) for c in clouds]


def assert_within_tolerance(found: MountCorrection, wanted: MountCorrection, start) -> None:
    for name, tolerance in ANGLE_TOLERANCE.items():
        assert abs(getattr(found, name) - getattr(wanted, name)) <= tolerance, (name, found, wanted)
    assert abs(found.height - wanted.height) <= HEIGHT_TOLERANCE, (found, wanted)
    assert abs(found.lateral - wanted.lateral) <= LATERAL_AT_CAMERA_TOLERANCE, (found, wanted)
    point = np.array([0.0, LOOKAHEAD, 0.0])
    moved = [c.motion(start.translation, AXES).apply(point)[0] for c in (found, wanted)]
    assert abs(moved[0] - moved[1]) <= LATERAL_TOLERANCE, (moved, found, wanted)


@pytest.mark.parametrize('off', [
    MountCorrection(math.radians(1.0), math.radians(1.5), math.radians(2.0), 0.05, 0.10),
    MountCorrection(math.radians(-1.0), math.radians(-1.5), math.radians(-2.0), -0.05, -0.10),
    MountCorrection(),
], ids=['off', 'off the other way', 'correct'])
@pytest.mark.slow  # a calibration drive rendered frame by frame
def test_a_stereo_mount_off_by_known_amounts_is_recovered(drive, off):
    # the URDF says the camera sits ``off`` from where it is; the correction takes it back
    true_mount = next(c.mount for c in drive if c.sensor == 'zed')
    start = off.corrected(true_mount, AXES)
    result = calibrate(lambda: with_stereo_mount(drive, start), SETTINGS)
    assert result.pairs_used == 12 and not result.pairs_refused
    assert_within_tolerance(result.correction, total_correction(start, true_mount, AXES), start)
    assert result.after.agreement >= 0.99 and abs(result.after.ground_offset) <= 0.005
    if off.vector().any():
        assert result.before.agreement < 0.9 and abs(result.before.ground_offset) > 0.1  # as it started: far off


# The ZED2i's specified depth noise: about 5 % of the range at 10 m (the simulator's default camera
# is a third of that).
SPEC_DISPARITY_NOISE = ZedModel().disparity_noise_px * 0.05 * 10.0 / float(ZedModel().depth_sigma(np.array(10.0)))


@pytest.mark.slow  # a calibration drive rendered frame by frame
def test_a_stereo_camera_at_its_specified_depth_noise_is_calibrated():
    # its ground scatters several centimetres (the limit was once 6 cm, and every pair was refused
    # as "no ground plane"); the plane through thousands of points still pins the mount: the
    # tolerances here are the noisier ground's, 0.3 deg and 3 cm
    clouds = drive_clouds(ZedModel(disparity_noise_px=SPEC_DISPARITY_NOISE))
    true_mount = next(c.mount for c in clouds if c.sensor == 'zed')
    off = MountCorrection(0.0, math.radians(3.0), 0.0, 0.0, 0.05)
    start = off.corrected(true_mount, AXES)
    result = calibrate(lambda: with_stereo_mount(clouds, start), SETTINGS)
    assert result.pairs_used == 12 and not result.pairs_refused
    error = result.correction.vector() - total_correction(start, true_mount, AXES).vector()
    assert np.all(np.abs(np.degrees(error[:3])) <= 0.3) and np.all(np.abs(error[3:]) <= 0.03), error
    assert result.after.agreement >= 0.98


def real_clouds(real_dir: Path, urdf: str) -> list[BagCloud]:
    tree = load_urdf(real_dir / f'vario700_sensorrig_{urdf}.urdf')
    out = []
    for sensor, name, recorded in (('ouster', 'ouster_frame_000.pcd', 0), ('zed', 'zed2i_frame_000.pcd', 10_000_000)):
        points = read_pcd(real_dir / name).xyz()
        out.append(BagCloud(topic=sensor, sensor=sensor, stamp=0.0, recorded_ns=recorded, points=points,
                            mount=tree.transform('base_link', FRAMES[sensor]), truth=None,
                            raw=b'', alpha=None, frame_id=FRAMES[sensor]))
    return out


def test_the_real_pair_from_the_kalibr_urdf_reaches_the_msa_agreement(real_dir):
    settings = DetectorSettings()
    start = calibrate(lambda: real_clouds(real_dir, 'msa'), settings).before.agreement
    result = calibrate(lambda: real_clouds(real_dir, 'kalibr'), settings)
    assert result.before.agreement < 0.95 and result.before.ground_offset < -0.4
    assert result.after.agreement >= max(start, 0.978) and abs(result.after.ground_offset) <= 0.02
    # from msa too; msa_new (the mount after the cameras moved, months after these frames) puts the
    # ZED's windrow outside the grid: refused, saying so
    from_msa = calibrate(lambda: real_clouds(real_dir, 'msa'), settings)
    assert from_msa.after.agreement >= from_msa.before.agreement and abs(from_msa.after.ground_offset) <= 0.02
    with pytest.raises(CalibrationError, match='0 rows in both lines, 3 needed .*needs a closer start'):
        calibrate(lambda: real_clouds(real_dir, 'msa_new'), settings)


