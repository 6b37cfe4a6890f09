"""The simulator's geometry: beams, ray casting, noise scaling, motion, ground truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from windrow_centerline.detection.detector import detect
from windrow_centerline.evaluation.metrics import error_summary, lateral_errors
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import as_byte_buffer, decode_xyz, field_view, xyz_view
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.resources import DEFAULT_URDF, config_file
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.field import Field, HeightRaster, Windrow, Wobble
from windrow_centerline.sim.motion import Drive, Oscillation
from windrow_centerline.sim.scenarios import NAMES, build
from windrow_centerline.sim.sensors import OusterModel, SurfaceSampler, ZedModel
from windrow_centerline.sim.truth import truth_in_vehicle

TREE = load_urdf(config_file(DEFAULT_URDF))
FLAT = Field((), stubble=0.0)
FLAT_RASTER = HeightRaster.build(FLAT, (-30, 30), (-30, 30), cell=0.1)
LOOKING_DOWN = RigidTransform.from_xyz_rpy((0, 0, 3.0), (0, 0, 0))


def test_ouster_beams_span_90_degrees_evenly():
    model = OusterModel()
    elevation = np.degrees(model.elevations())
    assert elevation.size == 128 and elevation[0] == pytest.approx(45) and elevation[-1] == pytest.approx(-45)
    np.testing.assert_allclose(np.diff(elevation), -90 / 127)
    directions = model.directions()
    assert directions.shape == (128, 1024, 3)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=-1), 1.0)
    np.testing.assert_allclose(np.degrees(np.arcsin(directions[:, 0, 2])), elevation)
    assert np.degrees(np.arctan2(directions[64, 256, 1], directions[64, 256, 0])) == pytest.approx(90)


def test_flat_ground_ranges_are_exact():
    # From 3 m up, a ray with downward component d_z meets the ground at 3 / -d_z.
    directions = OusterModel().directions().reshape(-1, 3)
    distance = FLAT_RASTER.cast(LOOKING_DOWN.translation, directions, 50.0)
    down = directions[:, 2] < -3.0 / 50.0
    np.testing.assert_allclose(distance[down], 3.0 / -directions[down, 2], atol=2e-4)
    assert np.isnan(distance[directions[:, 2] >= 0]).all()


def test_ray_meets_the_windrow_crest_and_flank():
    windrow = Windrow(width=1.6, height=0.5)
    field = Field((windrow,), stubble=0.0)
    raster = HeightRaster.build(field, (-5, 5), (-5, 5), cell=0.02)
    down = np.array([[0.0, 0.0, -1.0]])
    assert raster.cast(np.array([0.0, 0.0, 3.0]), down, 10.0)[0] == pytest.approx(2.5, abs=1e-3)
    # off the crest by 0.4 m (half of the half-width): height 0.5 * (1 - 0.25) ** 0.8
    expected = 3.0 - 0.5 * 0.75**0.8
    assert raster.cast(np.array([0.4, 0.0, 3.0]), down, 10.0)[0] == pytest.approx(expected, abs=2e-3)
    # a slanted ray from the side hits the near flank before the ground behind it
    ray = np.array([[1.0, 0.0, -0.5]]) / math.sqrt(1.25)
    hit = np.array([-3.0, 0.0, 1.5]) + raster.cast(np.array([-3.0, 0.0, 1.5]), ray, 20.0)[0] * ray[0]
    assert hit[0] < 0 and hit[2] == pytest.approx(float(field.height(hit[0], hit[1])), abs=2e-3)


def test_ouster_frame_layout_and_range_noise():
    model = OusterModel(columns=512, dropout=0.0)
    layout, data = model.capture(FLAT, FLAT_RASTER, LOOKING_DOWN, np.random.default_rng(1))
    assert (layout.height, layout.width, layout.point_step) == (128, 512, 48)
    view = xyz_view(layout, data)
    ring = field_view(layout, as_byte_buffer(data), 'ring')
    np.testing.assert_array_equal(ring[:, 0], np.arange(128))
    valid = view.any(axis=-1)
    assert not valid[:64].any()  # beams above the horizon see nothing
    points = view[valid]
    measured = np.linalg.norm(points, axis=1)
    exact = 3.0 / -(points[:, 2] / measured)
    assert np.std(measured - exact) == pytest.approx(model.range_noise, rel=0.1)


def test_zed_depth_noise_grows_with_the_square_of_depth():
    model = ZedModel(smooth_fraction=0.0)
    assert model.depth_sigma(10.0) / model.depth_sigma(5.0) == pytest.approx(4.0)
    assert model.depth_sigma(10.0) == pytest.approx(100 * 0.08 / (448 * 0.12))
    camera = RigidTransform.from_xyz_rpy((0, 0, 3.0), (0, 0.5, 0))  # pitched down 0.5 rad
    rng = np.random.default_rng(2)
    errors = {5.0: [], 9.0: []}
    for _ in range(3):
        points = decode_xyz(*model.capture(FLAT, FLAT_RASTER, camera, rng))
        world = camera.apply(points.astype(np.float64))
        depth = points[:, 0].astype(np.float64)
        # the depth at which this ray meets the flat ground exactly
        exact = depth * 3.0 / (3.0 - world[:, 2])
        for target in errors:
            band = np.abs(exact - target) < 0.25
            errors[target].append(depth[band] - exact[band])
    near, far = (np.std(np.concatenate(errors[t])) for t in (5.0, 9.0))
    assert near == pytest.approx(model.depth_sigma(5.0), rel=0.25)
    assert far / near == pytest.approx((9.0 / 5.0) ** 2, rel=0.25)


def test_zed_frame_has_the_datasets_size_and_clip():
    scenario = build('straight', 2.0, seed=1)
    raster = HeightRaster.build(scenario.surface, (-30, 30), (-15, 40))
    vehicle = scenario.drive.vehicle_to_world(0.0, scenario.surface)
    camera = vehicle @ TREE.transform('base_link', 'zed_left_camera_frame')
    layout, data = ZedModel().capture(scenario.surface, raster, camera, np.random.default_rng(0))
    points = decode_xyz(layout, data)
    assert layout.point_step == 16 and layout.height == 1
    assert 55_000 < points.shape[0] < 80_000  # the real frame: 65,390
    assert points[:, 0].max() <= 10.0 + 1e-6
    rgb = field_view(layout, as_byte_buffer(data), 'rgb').view(np.uint32)
    assert np.all(rgb >> 24 == 255)  # alpha 255 in the top byte, as the wrapper packs it
    assert len(np.unique(rgb & 0xFFFFFF)) == 2  # straw and stubble


def test_motion_angles_have_the_documented_signs():
    windrow = Windrow()
    left = np.array([-1.0, 0.0, 0.0])
    nose = np.array([0.0, 1.0, 0.0])
    rolled = Drive(windrow, roll=Oscillation(math.radians(5))).vehicle_to_world(0.0, FLAT)
    assert rolled.apply(left)[2] > 0.05
    pitched = Drive(windrow, pitch=Oscillation(math.radians(5))).vehicle_to_world(0.0, FLAT)
    assert pitched.apply(nose)[2] > 0.05
    yawed = Drive(windrow, yaw=Oscillation(math.radians(5))).vehicle_to_world(0.0, FLAT)
    assert yawed.apply(nose)[0] < -0.05  # nose turned left (towards -X)
    moved = Drive(windrow, speed=3.0, offset=Oscillation(0.4)).vehicle_to_world(2.0, FLAT)
    np.testing.assert_allclose(moved.translation, [0.4, 6.0, 0.0])


def test_ground_truth_is_the_windrow_seen_from_the_vehicle():
    rng = np.random.default_rng(3)
    windrow = Windrow(x0=0.2, bend=1.0, bend_length=40.0, meander=Wobble.random(rng, 0.03, (3, 10)))
    field = Field((windrow,), slope_x=0.03, roughness=Wobble.random(rng, 0.02, (2, 6), two_d=True))
    drive = Drive(windrow, offset=Oscillation(-0.3), yaw=Oscillation(0.05), roll=Oscillation(0.02))
    vehicle = drive.vehicle_to_world(1.5, field)
    truth = truth_in_vehicle(windrow, field, vehicle)
    world = vehicle.apply(truth.centre)
    np.testing.assert_allclose(world[:, 0], windrow.centre(world[:, 1]), atol=1e-9)
    np.testing.assert_allclose(world[:, 2], field.height(world[:, 0], world[:, 1]), atol=1e-9)
    half = vehicle.apply(truth.right)[:, 0] - vehicle.apply(truth.left)[:, 0]
    assert np.all(half > 0.9 * windrow.width)
    # at the vehicle, the windrow centre is 0.3 m to its right (+x), with the meander
    at_vehicle = truth.lateral_at(np.array([0.0]))[0]
    assert at_vehicle == pytest.approx(0.3 + windrow.meander(np.zeros(1), np.array([vehicle.translation[1]]))[0],
                                       abs=0.02)


def test_truth_has_no_windrow_in_gaps_and_past_the_end():
    windrow = Windrow(end=8.0, gaps=((3.0, 5.0),))
    truth = truth_in_vehicle(windrow, FLAT, Drive(windrow).vehicle_to_world(0.0, FLAT))
    lateral = truth.lateral_at(np.array([1.0, 4.0, 6.0, 9.0]))
    assert np.isfinite(lateral[[0, 2]]).all() and np.isnan(lateral[[1, 3]]).all()


@pytest.mark.parametrize('name', NAMES)
def test_scenarios_build(name):
    scenario = build(name, 4.0, seed=5)
    assert scenario.followed is scenario.surface.windrows[0]
    assert 1.0 <= scenario.followed.width <= 2.0 and 0.2 <= scenario.followed.height <= 0.6
    assert 5 / 3.6 <= scenario.drive.speed <= 15 / 3.6


def test_wobble_rms_and_scaling():
    wobble = Wobble.random(np.random.default_rng(1), 0.06, (2.0, 8.0))
    assert wobble.rms == pytest.approx(0.06)  # 4 terms of 0.06 * sqrt(2 / 4) in quadrature
    y = np.arange(0.0, 20000.0, 0.05)  # a long run: the sinusoids' cross terms average out
    assert np.sqrt(np.mean(wobble(np.zeros_like(y), y) ** 2)) == pytest.approx(0.06, rel=0.02)
    scaled = wobble.with_rms(0.02)
    assert scaled.rms == pytest.approx(0.02)
    assert scaled.wavenumbers == wobble.wavenumbers and scaled.phases == wobble.phases
    np.testing.assert_allclose(scaled(np.zeros(5), y[:5]), wobble(np.zeros(5), y[:5]) / 3)
    assert wobble.with_rms(0.0) == Wobble() and Wobble().with_rms(0.0) == Wobble()
    with pytest.raises(ValueError, match='no shape'):
        Wobble().with_rms(0.01)


def test_scenarios_irregularity_is_set_with_the_drawn_shapes_kept():
    own = build('irregular_stress', 2.0, seed=7)
    assert own.followed.meander.rms == pytest.approx(0.06) and own.followed.height_wobble.rms == pytest.approx(0.25)
    # the realistic lumpy windrow is the same draw, its section varying +-10 % as a real one measured
    real = build('irregular', 2.0, seed=7)
    assert real.followed.meander == own.followed.meander and real.followed.width == own.followed.width
    assert real.followed.height_wobble.rms == pytest.approx(0.10) == real.followed.width_wobble.rms
    milder = build('irregular_stress', 2.0, seed=7, meander=0.03, section=0.08)
    assert milder.followed is milder.surface.windrows[0]  # the field and the drive share the one windrow
    assert milder.followed.meander.rms == pytest.approx(0.03)
    assert milder.followed.width_wobble.rms == pytest.approx(0.08) == milder.followed.height_wobble.rms
    y = np.linspace(0.0, 30.0, 301)
    zero = np.zeros_like(y)
    np.testing.assert_allclose(milder.followed.meander(zero, y), own.followed.meander(zero, y) / 2, atol=1e-12)
    np.testing.assert_allclose(milder.followed.height_wobble(zero, y), own.followed.height_wobble(zero, y) * 0.32,
                               atol=1e-12)
    # everything else as the seed drew it: the course, base section, the ground, the drive
    assert milder.followed.width == own.followed.width
    assert milder.followed.course(y) == pytest.approx(own.followed.course(y))
    assert milder.surface.roughness == own.surface.roughness and milder.drive.offset == own.drive.offset
    # the scenario's own values change nothing; 0 takes the irregularity off
    same = build('irregular_stress', 2.0, seed=7, meander=0.06, section=0.25)
    np.testing.assert_allclose(same.surface.height(zero, y), own.surface.height(zero, y), atol=1e-12)
    flat = build('straight', 2.0, seed=7, meander=0.0, section=0.0)
    assert flat.followed.centre(y) == pytest.approx(flat.followed.course(y))
    np.testing.assert_allclose(flat.followed.section(y)[1], flat.followed.height)
    for bad, match in (({'meander': 0.5}, 'meander 0.5 m is outside 0-0.2 m'),
                       ({'section': -0.1}, 'section variation -0.1 is outside 0-0.35')):
        with pytest.raises(ValueError, match=match):
            build('irregular', 2.0, seed=7, **bad)




def test_detector_on_a_simulated_frame_is_within_the_cell_bound():
    scenario = build('straight', 2.0, seed=4)
    raster = HeightRaster.build(scenario.surface, (-30, 30), (-15, 40))
    vehicle = scenario.drive.vehicle_to_world(1.0, scenario.surface)
    lidar = TREE.transform('base_link', 'os_sensor')
    layout, data = OusterModel().capture(scenario.surface, raster, vehicle @ lidar, np.random.default_rng(0))
    line = detect(xyz_view(layout, data), lidar, DetectorSettings()).centerline
    errors = lateral_errors(line.xyz(), truth_in_vehicle(scenario.followed, scenario.surface, vehicle).centre)
    summary = error_summary([errors], 1)
    assert len(line) == 6 and summary['max'] < 0.1  # a quarter of a 0.4 m cell


@pytest.mark.slow  # six sloped scenes through three settings
def test_ground_model_and_fit_beat_the_paper_on_sloped_ground():
    # The paper's per-row threshold on raw z leans uphill on a 6 % cross slope (15 cm measured on
    # the scenario set); the row ground line and the robust quadratic take that out.
    from windrow_centerline.evaluation.settings_accuracy import (  # noqa: PLC0415
        IMPROVED,
        PAPER,
        scenario_errors,
    )

    row_line = DetectorSettings(ground_model='row_line')
    paper, improved, per_row = scenario_errors(build('slope', 3.0, seed=2), [PAPER, IMPROVED, row_line],
                                               [0.5, 1.5, 2.5], seed=2)
    assert paper['ouster']['rmse'] > 0.08 and paper['zed']['rmse'] > 0.08
    assert per_row['ouster']['rmse'] < 0.02 and per_row['zed']['rmse'] < 0.03
    # the default shares one cross slope over the grid (the real ZED's far rows mislead a line per
    # row); the 1.5 cm ground roughness tilts single rows by up to a few %: half a centimetre more
    assert improved['ouster']['rmse'] < 0.025 and improved['zed']['rmse'] < 0.03
    assert improved['ouster']['frames_with_line'] == 1.0


def test_surface_sampler_lies_on_the_true_surface_about_the_vehicle():
    # Sloped, rough ground with a windrow, the vehicle moved, turned and rolled: every sample, taken
    # back to the world, is at the surface's height where it lies, one per 3 cm square of the region.
    surface = Field((Windrow(x0=0.3, width=1.6, height=0.4),), slope_x=0.06, slope_y=0.03,
                    roughness=Wobble.random(np.random.default_rng(1), 0.015, (1.5, 8.0), two_d=True))
    vehicle = RigidTransform.from_xyz_rpy((0.5, 20.0, float(surface.ground(np.array(0.5), np.array(20.0)))),
                                          (0.02, -0.01, 0.2))
    sampler = SurfaceSampler()
    points = sampler.sample(surface, vehicle, np.random.default_rng(0))
    assert points.shape == (200 * 267, 3)
    world = vehicle.apply(points)
    np.testing.assert_allclose(world[:, 2], surface.height(world[:, 0], world[:, 1]), atol=1e-9)
    # in base_link: the region, half a spacing of jitter and at most 1 cm (the roll and pitch on the
    # ground's and hay's height over base_link) beyond it
    assert points[:, 0].min() > -3.025 and points[:, 0].max() < 3.025
    assert points[:, 1].min() > 2.975 and points[:, 1].max() < 11.025
    assert world[:, 2].max() > 0.4 + 0.06 * 0.3 + 0.03 * 20 - 0.1  # the crest is sampled


def test_the_papers_lean_on_sloped_ground_is_the_methods_own():
    # Seen perfectly (the true surface, no sensor), the paper's raw-z threshold still leans uphill on
    # the 6 % cross slope: 10.3 cm RMSE over seeds 0-4, with the sensors 11.3; the defaults' own
    # error is the 1.5 cm ground roughness under the windrow and its 1 m rows (1.0 cm).
    from windrow_centerline.evaluation.settings_accuracy import (  # noqa: PLC0415
        IMPROVED,
        PAPER,
        scenario_errors,
    )

    paper, improved = scenario_errors(build('slope', 3.0, seed=2), [PAPER, IMPROVED], [0.5, 1.5, 2.5], seed=2,
                                      observation='perfect')
    assert paper['ouster']['rmse'] > 0.05 and paper['zed']['rmse'] > 0.05
    assert improved['ouster']['rmse'] < 0.015 and improved['zed']['rmse'] < 0.015
    assert improved['ouster']['frames_with_line'] == 1.0
    with pytest.raises(ValueError, match="observation 'ideal'"):
        scenario_errors(build('slope', 3.0, seed=2), [PAPER], [0.5], observation='ideal')








def test_accuracy_pools_the_errors_of_all_seeds():
    # Two seeds of one scenario, every candidate with the same errors: the pooled RMSE is over all
    # four frames' rows, not the mean of the two seeds' RMSEs; the max is the largest of them.
    # Per distance band, the points lying in it (how far ahead each is) and the frames with one.
    from windrow_centerline.evaluation.metrics import FrameErrors  # noqa: PLC0415
    from windrow_centerline.evaluation.settings_accuracy import CANDIDATES, pooled  # noqa: PLC0415

    frames = {0: FrameErrors([np.array([0.01, -0.01]), np.array([np.nan, 0.02])],
                             [np.array([4.5, 7.0]), np.array([5.0, 9.0])]),
              1: FrameErrors([np.array([0.04]), np.array([])], [np.array([8.5]), np.array([])])}
    results = {('straight', seed): [{'ouster': per_frame, 'zed': per_frame} for _ in CANDIDATES]
               for seed, per_frame in frames.items()}
    summary = pooled(results, ['straight'], [0, 1])
    assert len(summary) == len(CANDIDATES)
    ouster = summary[0]['ouster']
    assert ouster['rmse'] == pytest.approx(np.sqrt(np.mean(np.square([0.01, 0.01, 0.02, 0.04]))))
    assert ouster['max'] == pytest.approx(0.04) and ouster['points'] == 4
    assert ouster['frames_with_line'] == pytest.approx(3 / 4)
    bands = ouster['bands']
    assert list(bands) == ['4-6 m', '6-8 m', '8-10 m']
    assert [bands[b]['points'] for b in bands] == [1, 1, 2]
    assert bands['4-6 m']['rmse'] == pytest.approx(0.01) and bands['6-8 m']['bias'] == pytest.approx(-0.01)
    assert bands['8-10 m']['rmse'] == pytest.approx(np.sqrt((0.02**2 + 0.04**2) / 2))
    assert bands['8-10 m']['frames_with_line'] == pytest.approx(2 / 4)
    # how far the RMSE moves over the seeds drawn again: from seed 0's alone to seed 1's alone
    assert ouster['rmse_spread'] == pytest.approx([np.sqrt((0.01**2 * 2 + 0.02**2) / 3), 0.04])
    # the seeds' frames are pooled, not moved: the inputs are as they were
    assert len(frames[0].errors) == 2 and len(frames[1].forward) == 2








