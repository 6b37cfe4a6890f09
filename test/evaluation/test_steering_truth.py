"""The steering law scored on where the tractor goes (evaluation/steering_truth.py): the tractor's
actuator, its figures, and the law chosen against pure pursuit on the true windrow."""

from __future__ import annotations

import math

import numpy as np
import pytest

from windrow_centerline.evaluation.steering_truth import LAW_ROWS, cross_track, law_figures, tractor_figures
from windrow_centerline.sim.motion import SteeredDrive, SteeringActuator
from windrow_centerline.sim.scenarios import build


def test_the_actuator_lags_and_keeps_to_its_rate():
    slow = SteeringActuator(lag=0.25, rate=10.0)
    assert slow.answer(0.0, 0.1, 0.25) == pytest.approx(0.1 * (1 - math.exp(-1)))  # one time constant
    assert SteeringActuator(lag=0.25, rate=0.15).answer(0.0, 0.1, 0.25) == pytest.approx(0.15 * 0.25)
    assert slow.answer(0.0, 1.0, 100.0) == pytest.approx(0.2)  # its maximum, a 5 m turning radius


def test_a_steered_tractor_answers_through_its_actuator():
    scenario = build('straight', 4.0, 3)
    steered = SteeredDrive(scenario.drive, 0.0, SteeringActuator(lag=0.25, rate=10.0))
    steered.steer(0.0, 0.02, scenario.surface)
    assert steered.curvature(0.25, scenario.surface) == pytest.approx(0.02 * (1 - math.exp(-1)), rel=0.01)
    assert steered.yaw_rate(2.0, scenario.surface) == pytest.approx(scenario.drive.speed * 0.02, rel=0.01)


def test_a_look_ahead_along_the_drive_does_not_fix_it():
    scenario = build('headland', 8.0, 3)  # its field's raster looks along the whole drive
    steered = SteeredDrive(scenario.drive, 0.0, SteeringActuator(lag=0.25, rate=10.0))
    straight_on = steered.vehicle_to_world(8.0, scenario.surface).translation.copy()
    steered.steer(0.5, 0.05, scenario.surface)
    assert steered.curvature(2.0, scenario.surface) == pytest.approx(0.05, rel=0.01)
    assert abs(steered.vehicle_to_world(8.0, scenario.surface).translation[0] - straight_on[0]) > 1.0


def test_settled_is_staying_within_3_cm_for_2_s():
    times = np.arange(0.0, 10.0, 0.1)
    offsets = np.where(times < 3.0, 0.5 * np.exp(-times), 0.01)  # closing in to 2.7 cm at 2.9 s, then 1 cm
    figures = tractor_figures(times, offsets)
    assert figures.settle_s == pytest.approx(2.9) and figures.max == pytest.approx(0.5 * math.exp(-2.9))
    never = tractor_figures(times, np.where(times % 1.0 < 0.5, 0.0, 0.04))
    assert never.settle_s == math.inf and math.isnan(never.rmse)
    late = tractor_figures(times, offsets, since=5.0)
    assert late.settle_s == 0.0 and late.rmse == pytest.approx(0.01)


def test_the_tractor_is_scored_against_the_windrow_s_course_not_the_hay_s_meander():
    scenario = build('straight', 2.0, 3)
    windrow = scenario.followed
    assert windrow.meander.rms > 0.01
    pose = scenario.drive.vehicle_to_world(1.0, scenario.surface)
    course, hay = cross_track(windrow, scenario.surface, pose)
    y = float(pose.translation[1])
    assert abs(hay - course) == pytest.approx(abs(float(windrow.meander(np.zeros(1), np.array([y]))[0])), abs=0.003)


ROWS = {row.name: row for row in LAW_ROWS}


def test_on_s_curves_the_vehicle_law_keeps_the_tractor_on_the_windrow_where_pure_pursuit_cuts_the_bends():
    pure_pursuit = law_figures(ROWS['pure pursuit, 6 m (the paper)'])
    vehicle = law_figures(ROWS['vehicle, odometry'])
    without_odometry = law_figures(ROWS['vehicle, no odometry'])
    # the targets on the true windrow: 2 cm RMSE, 5 cm max on S-curves down to 30 m radius
    assert vehicle.rmse <= 0.02 and vehicle.max <= 0.05, vehicle
    assert without_odometry.rmse <= 0.02 and without_odometry.max <= 0.05, without_odometry
    assert pure_pursuit.rmse > 2 * vehicle.rmse and pure_pursuit.max > 0.05, pure_pursuit  # cuts every bend


@pytest.mark.slow  # two more closed-loop S-curve drives
@pytest.mark.parametrize('name', ['vehicle, 5 km/h', 'vehicle, 15 km/h'])
def test_the_vehicle_law_holds_from_5_to_15_km_h(name):
    figures = law_figures(ROWS[name])
    assert figures.rmse <= 0.02 and figures.max <= 0.05, figures

