"""The simulator's geometry: beams, ray casting, noise scaling, motion, ground truth."""

from __future__ import annotations

import json
import math
from pathlib import Path
import re

import numpy as np
import pytest

from windrow_centerline.detection.detector import detect
from windrow_centerline.evaluation.metrics import error_summary, lateral_errors
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.cloud import as_byte_buffer, decode_xyz, field_view, xyz_view
from windrow_centerline.io.urdf import load_urdf
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.resources import DEFAULT_URDF, config_file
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


def test_accuracy_command_sets_the_irregularity(tmp_path, capsys):
    # seen perfectly, the irregular windrow's error is mostly its meander and section (seeds 0-1,
    # 3 frames: 0.97 cm); both off, what is left is the ground's roughness (0.31 cm)
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    common = ['--observation', 'perfect', '--scenarios', 'irregular_stress', '--seeds', '0', '1', '--frames', '3',
              '--candidates', 'default', '--cluster', 'none']
    rmse, lumps = {}, {}
    for label, extra in (('own', []), ('off', ['--meander', '0', '--section', '0'])):
        out = tmp_path / f'{label}.json'
        assert main([*common, *extra, '--json', str(out)]) == 0
        figures = json.loads(out.read_text())
        rmse[label] = figures['scenarios']['irregular_stress']['default']['ouster']['rmse']
        lumps[label] = figures['scenarios']['irregular_stress']['default']['ouster']['crest_variation']
    assert figures['irregularity'] == {'meander': 0.0, 'section': 0.0}
    printed = capsys.readouterr().out
    assert 'meander 0 m, section +-0 %' in printed
    assert rmse['off'] < 0.005 < 0.008 < rmse['own'], rmse
    # the crest read along the rows: +-25 % drawn (read 17.6 %); none drawn leaves the ground's
    # roughness under the crest (1.5 cm of about 0.35 m: read 2.2 %)
    assert lumps['off'] < 0.05 < 0.12 < lumps['own'] < 0.35, lumps
    zed_off = figures['scenarios']['irregular_stress']['default']['zed']['crest_variation']
    # the printed line carries the JSON's figures (the last run's: both off)
    assert re.search(rf"crest variation along the rows .*: irregular_stress {100 * lumps['off']:.1f} / {100 * zed_off:.1f}\n",
                     printed)
    assert main([*common, '--section', '0.5']) == 2
    assert 'section variation 0.5 is outside 0-0.35' in capsys.readouterr().err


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


def test_ground_model_and_fit_beat_the_paper_on_sloped_ground():
    # The paper's per-row threshold on raw z leans uphill on a 6 % cross slope (15 cm measured on
    # the scenario set); the row ground line and the robust quadratic take that out.
    from windrow_centerline.evaluation.settings_accuracy import (  # noqa: PLC0415
        IMPROVED,
        PAPER,
        scenario_errors,  # noqa: PLC0415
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
        scenario_errors,  # noqa: PLC0415
    )

    paper, improved = scenario_errors(build('slope', 3.0, seed=2), [PAPER, IMPROVED], [0.5, 1.5, 2.5], seed=2,
                                      observation='perfect')
    assert paper['ouster']['rmse'] > 0.05 and paper['zed']['rmse'] > 0.05
    assert improved['ouster']['rmse'] < 0.015 and improved['zed']['rmse'] < 0.015
    assert improved['ouster']['frames_with_line'] == 1.0
    with pytest.raises(ValueError, match="observation 'ideal'"):
        scenario_errors(build('slope', 3.0, seed=2), [PAPER], [0.5], observation='ideal')


def test_accuracy_command_scores_the_perfect_observation(tmp_path, capsys):
    # The command's --observation reaches every candidate: both columns see the same surface (the
    # stereo settings lent the LiDAR settings' ground on it), and the paper's lean is in its JSON.
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    out = tmp_path / 'perfect.json'
    assert main(['--observation', 'perfect', '--scenarios', 'slope', '--seeds', '2', '--frames', '3',
                 '--seconds', '3', '--cluster', 'none', '--bands', '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'seen by the true surface' in printed and printed.count('8-10 m') == 6  # each candidate's bands
    figures = json.loads(out.read_text())
    assert figures['observation'] == 'perfect'
    slope = figures['scenarios']['slope']
    assert slope['paper']['ouster']['rmse'] > 0.05 and slope['default']['ouster']['rmse'] < 0.015
    # the paper's lean puts rows over the 6 cm bound, the defaults' none
    assert slope['paper']['ouster']['over_bound'] > 0 and slope['default']['ouster']['over_bound'] == 0
    assert slope['default']['zed']['rmse'] == pytest.approx(slope['default']['ouster']['rmse'], abs=0.002)
    # the verdict against the targets follows the figures: the paper's lean misses both on the slope
    paper_verdict, default_verdict = figures['targets']['paper']['ouster'], figures['targets']['default']['ouster']
    assert paper_verdict['rmse_missed'] == {'slope': pytest.approx(slope['paper']['ouster']['rmse'])}
    assert paper_verdict['max_missed'] == {'slope': slope['paper']['ouster']['bound_band']['over_bound']}  # 4-8 m
    assert default_verdict['rmse_met'] == default_verdict['p99_met'] == default_verdict['max_met'] == ['slope']
    assert figures['targets']['default']['zed']['rmse_bound'] == pytest.approx(0.03)
    assert figures['targets']['default']['zed']['p99_bound'] == pytest.approx(0.05)
    assert re.search(r'\n  paper +ouster RMSE 0 \(slope \d+\.\d\d cm\) p99 0 \(slope \d+\.\d cm\) '
                     r'max 0 \(slope \d+ points\)', printed)
    assert re.search(r'\n  default +ouster RMSE 1 p99 1 max 1; zed RMSE 1 p99 1 max 1\n', printed)
    # every row point lies in one of the three bands (4-10 m), and the defaults hold in each
    bands = slope['default']['ouster']['bands']
    assert sum(band['points'] for band in bands.values()) == slope['default']['ouster']['points']
    assert all(band['points'] > 0 and band['rmse'] < 0.015 for band in bands.values())


def test_exact_depth_takes_only_the_stereo_depth_noise_away(monkeypatch, tmp_path, capsys):
    # --observation exact_depth renders the ZED without its disparity error and changes nothing
    # else: the Ouster's model and the ZED's others are those of the sensors observation.
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415
    from windrow_centerline.evaluation import settings_accuracy as accuracy  # noqa: PLC0415

    given = {}

    class Recording(accuracy.Renderer):
        def __init__(self, scenario, models, tree=None):
            given[len(given)] = dict(models)
            super().__init__(scenario, models, tree)

    monkeypatch.setattr(accuracy, 'Renderer', Recording)
    scenario = build('straight', 2.0, seed=2)
    (sensors,) = accuracy.scenario_errors(scenario, [accuracy.IMPROVED], [1.0], seed=2)
    (exact,) = accuracy.scenario_errors(scenario, [accuracy.IMPROVED], [1.0], seed=2, observation='exact_depth')
    assert given[0]['ouster'] == given[1]['ouster'] == OusterModel()
    assert given[0]['zed'] == ZedModel() and given[0]['zed'].disparity_noise_px > 0
    assert given[1]['zed'] == ZedModel(disparity_noise_px=0.0)
    assert exact['zed']['rmse'] != sensors['zed']['rmse']
    out = tmp_path / 'exact.json'
    assert main(['--observation', 'exact_depth', '--scenarios', 'straight', '--seeds', '2', '--frames', '2',
                 '--seconds', '2', '--candidates', 'default', '--cluster', 'none', '--json', str(out)]) == 0
    assert 'seen by the sensors (the ZED without depth noise)' in capsys.readouterr().out
    assert json.loads(out.read_text())['observation'] == 'exact_depth'


def test_accuracy_command_pools_the_scenario_set(tmp_path, capsys):
    # The targets are set on the scenario set: besides each scenario, its frames as one sample.
    # Its RMSE is the scenarios' pooled by their points (not the mean of their RMSEs), its points
    # over 6 cm their sum; the paper's lean on the slope weighs in by its own points only.
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    out = tmp_path / 'set.json'
    assert main(['--observation', 'perfect', '--scenarios', 'straight', 'slope', '--seeds', '2', '--frames', '2',
                 '--seconds', '2', '--cluster', 'none', '--candidates', 'paper', 'default', '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    for label in ('paper', 'default'):
        for sensor in ('ouster', 'zed'):
            parts = [figures['scenarios'][name][label][sensor] for name in ('straight', 'slope')]
            whole = figures['set'][label][sensor]
            assert whole['points'] == sum(p['points'] for p in parts) > 0
            assert whole['over_bound'] == sum(p['over_bound'] for p in parts)
            assert whole['bound_band']['over_bound'] == sum(p['bound_band']['over_bound'] for p in parts)
            assert whole['rmse'] == pytest.approx(np.sqrt(sum(p['points'] * p['rmse'] ** 2 for p in parts)
                                                          / whole['points']))
            assert whole['max'] == pytest.approx(max(p['max'] for p in parts))
    paper = figures['set']['paper']['ouster']
    assert re.search(r'\nall 2 +paper ', printed)
    near = paper['bound_band']  # the points 4-8 m ahead, where the 6 cm bound holds
    assert (f"  paper      ouster {100 * paper['rmse']:.2f} cm, {near['over_bound']} of {near['points']} "
            f"({100 * near['over_bound'] / near['points']:.2f} %)") in printed


def test_accuracy_pools_the_errors_of_all_seeds():
    # Two seeds of one scenario, every candidate with the same errors: the pooled RMSE is over all
    # four frames' rows, not the mean of the two seeds' RMSEs; the max is the largest of them.
    from windrow_centerline.evaluation.settings_accuracy import CANDIDATES, pooled  # noqa: PLC0415

    # Per distance band, the points lying in it (how far ahead each is) and the frames with one.
    from windrow_centerline.evaluation.metrics import FrameErrors  # noqa: PLC0415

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


@pytest.mark.slow  # renders several drives
def test_accuracy_command_scores_your_own_settings(tmp_path, capsys):
    # The paper's params file scored as 'yours' next to the built-in paper candidate: the same
    # frames and settings, so the same figures (and far from the defaults' on the 6 % slope).
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    paper_file = Path(__file__).resolve().parents[2] / 'config' / 'windrow_centerline_paper.yaml'
    out = tmp_path / 'yours.json'
    quick = ['--scenarios', 'slope', '--seeds', '2', '--frames', '2', '--seconds', '2', '--cluster', 'none']
    assert main([*quick, '--candidates', 'paper', 'default', '--params', str(paper_file), '--json', str(out)]) == 0
    figures = json.loads(out.read_text())
    assert list(figures['settings']) == ['paper', 'default', 'yours']
    assert figures['settings']['default'] == {} and figures['settings']['yours']['centerline_fit'] == 'moving_average'
    slope = figures['scenarios']['slope']
    assert slope['yours'] == slope['paper']
    assert slope['paper']['ouster']['rmse'] > 3 * slope['default']['ouster']['rmse']
    # a sweep: one candidate per combination, named by its values; --set applies to all of them
    assert main([*quick, '--candidates', 'none', '--set', 'ground_model=none',
                 '--sweep', 'centerline_fit=moving_average,line',
                 '--json', str(out)]) == 0
    figures = json.loads(out.read_text())
    assert list(figures['settings']) == ['centerline_fit=moving_average', 'centerline_fit=line']
    assert figures['settings']['centerline_fit=line'] == {'centerline_fit': 'line', 'ground_model': 'none'}
    # your settings equal to the defaults: no difference to them, over any draw of the seeds
    capsys.readouterr()
    two_seeds = ['--scenarios', 'slope', '--seeds', '2', '3', '--frames', '2', '--seconds', '2', '--cluster', 'none']
    assert main([*two_seeds, '--candidates', 'paper', 'default', '--set', 'fit_residual_sigma=0.005',
                 '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert figures['against_default']['yours']['ouster']['slope'] == {'difference': 0.0, 'spread': [0.0, 0.0]}
    paper = figures['against_default']['paper']['zed']['slope']
    slope = figures['scenarios']['slope']
    assert paper['difference'] == pytest.approx(slope['paper']['zed']['rmse'] - slope['default']['zed']['rmse'])
    assert 0 < paper['spread'][0] <= paper['difference'] <= paper['spread'][1]
    assert re.search(r'\n  yours +ouster slope \+0\.00 \[\+0\.00, \+0\.00\]; zed slope \+0\.00', printed)
    low, high = slope['paper']['ouster']['rmse_spread']
    assert low <= slope['paper']['ouster']['rmse'] <= high
    assert f"ouster RMSE 0 (slope {100 * slope['paper']['ouster']['rmse']:.2f} cm [{100 * low:.2f}, " in printed
    assert main([*quick, '--candidates', 'none']) == 2
    assert 'nothing to score' in capsys.readouterr().err
    assert main([*quick, '--candidates', 'best']) == 2
    assert 'unknown candidate best' in capsys.readouterr().err
    assert main([*quick, '--set', 'x_grid_resolution=-1']) == 2
    assert 'x_grid_resolution must be >=' in capsys.readouterr().err


@pytest.mark.slow
def test_accuracy_and_guidance_on_a_dask_cluster_give_the_same_figures(tmp_path):
    pytest.importorskip('distributed', reason='Dask is not installed (requirements.txt pins it)')
    from windrow_centerline.cli.accuracy import main as accuracy  # noqa: PLC0415
    from windrow_centerline.cli.guidance_report import main as guidance  # noqa: PLC0415

    for tool, args in ((accuracy, ['--scenarios', 'slope', 'curve', '--seeds', '2', '--frames', '2', '--seconds', '2',
                                   '--candidates', 'default']),
                       (guidance, ['--scenarios', 'straight', '--seconds', '2', '--empty-metres', '0'])):
        figures = {}
        for cluster in ('none', 'local:2'):
            out = tmp_path / f'{cluster.replace(":", "_")}.json'
            assert tool([*args, '--cluster', cluster, '--json', str(out)]) == 0
            figures[cluster] = out.read_text()
        assert figures['none'] == figures['local:2']


def test_guidance_command_drives_a_stereo_only_rig(tmp_path, capsys):
    # sensors: [zed], as a rig without a LiDAR runs the node: its own ground (lidar_rows has no
    # LiDAR to lend one, so grid_slope), the target reported on the regular scenarios only
    from windrow_centerline.cli.guidance_report import main  # noqa: PLC0415

    out = tmp_path / 'zed.json'
    assert main(['--scenarios', 'straight', '--seconds', '2', '--empty-metres', '0', '--sensors', 'zed',
                 '--cluster', 'none', '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    straight = json.loads(out.read_text())['straight']
    assert straight['frames'] == straight['in_view_frames'] == 20  # 10 Hz, the ZED's frames only
    assert 'ouster_line' not in straight['jitter'] and 'zed_line' in straight['jitter']
    assert straight['detected_share_in_view'] > 0.8 and straight['lookahead_rmse'] < 0.03
    met = int(straight['lookahead_rmse'] <= 0.015)
    assert f'look-ahead RMSE target 1.5 cm (zed): met on {met} of 1' in printed


def test_accuracy_reports_the_stress_windrow_without_a_target(tmp_path, capsys):
    from windrow_centerline.cli.accuracy import main  # noqa: PLC0415

    out = tmp_path / 'stress.json'
    assert main(['--observation', 'perfect', '--scenarios', 'straight', 'slope', 'irregular_stress', '--seeds', '2',
                 '--frames', '2', '--seconds', '2', '--cluster', 'none', '--candidates', 'default',
                 '--json', str(out)]) == 0
    printed = capsys.readouterr().out
    figures = json.loads(out.read_text())
    assert 'irregular_stress' in figures['scenarios']  # scored and printed
    verdict = figures['targets']['default']['zed']
    assert verdict['scenarios'] == 2 and 'irregular_stress' not in verdict['rmse_met'] + list(verdict['rmse_missed'])
    assert 'scenarios met of 2 (irregular_stress: reported, no target)' in printed
    set_points = figures['set']['default']['ouster']['points']  # the set is the scenarios with a target
    assert set_points == sum(figures['scenarios'][n]['default']['ouster']['points'] for n in ('straight', 'slope'))
    assert re.search(r'\nall 2 +default ', printed) and 'ZED RMSE / Ouster RMSE' in printed
