"""Offline evaluation: scores by hand, summary statistics, truth error, the sweep."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from windrow_centerline.evaluation.bags import (
    FrameLine,
    agreement_summary,
    analyzer_score,
    bag_lines,
    paper_score_of,
    rows_summary,
    section_summary,
    truth_summary,
)
from windrow_centerline.evaluation.metrics import (
    FrameErrors,
    crest_variation,
    error_summary,
    rmse_difference,
    rmse_spread,
    seed_squares,
    target_verdict,
)
from windrow_centerline.settings import DetectorSettings

ROWS = (4.5, 5.5, 6.5, 7.5, 8.5, 9.5)


def line(lateral, forward=ROWS):
    lateral = np.broadcast_to(np.asarray(lateral, dtype=np.float64), (len(forward),))
    return np.column_stack([lateral, forward, np.full(len(forward), 0.3)])


def frame(lateral, forward=ROWS, sensor='ouster', stamp=0.0, recorded_s=0.0, truth=None):
    """A FrameLine on the default grid (rows of 1 m from 4 m): each point in the row it lies in."""
    rows = np.floor(np.asarray(forward, dtype=np.float64) - 4.0).astype(np.int64)
    return FrameLine(sensor=sensor, stamp=stamp, recorded_s=recorded_s, line=line(lateral, forward), rows=rows, truth=truth)


def test_paper_score_by_hand():
    # 5 cm apart on every row: 0.95; the sign does not matter
    assert paper_score_of(frame(0.10), frame(0.05)) == pytest.approx(0.95)
    assert paper_score_of(frame(0.05), frame(0.10)) == pytest.approx(0.95)
    # only the rows both have count: rows 4.5 and 5.5 with offsets +0.1 and -0.3 -> mean -0.1
    a = frame([0.1, -0.3], forward=(4.5, 5.5))
    b = frame([0.0, 0.0, 5.0], forward=(4.5, 5.5, 6.5))  # a row only b has: ignored
    assert paper_score_of(a, b) == pytest.approx(0.9)
    assert paper_score_of(frame(0.0, forward=(4.5,)), frame(0.0, forward=(9.5,))) is None
    # each sensor reads a row where its points lie: the same row pairs, wherever in it
    assert paper_score_of(frame([0.1, 0.1], forward=(4.2, 5.9)), frame([0.0, 0.0], forward=(4.8, 5.1))) \
        == pytest.approx(0.9)
    # ... and compares the lines at one forward distance: two sensors on one line at a 10 %
    # heading, reading each row 0.6 m apart along it, agree (their points differ by 6 cm)
    on_line = lambda forward: 0.1 * np.asarray(forward)  # noqa: E731
    a, b = (4.2, 5.2, 6.7), (4.8, 5.6, 6.1)
    assert paper_score_of(frame(on_line(a), forward=a), frame(on_line(b), forward=b)) == pytest.approx(1.0)
    assert paper_score_of(frame(on_line(a) + 0.03, forward=a), frame(on_line(b), forward=b)) == pytest.approx(0.97)
    # two rows' points at one forward position (degenerate: on their common boundary): no NaN
    degenerate = FrameLine(sensor='zed', stamp=0.0, recorded_s=0.0, line=line([0.0, 0.1], forward=(5.0, 5.0)),
                           rows=np.array([0, 1]), truth=None)
    assert paper_score_of(frame([0.0, 0.1], forward=(4.9, 5.1)), degenerate) == pytest.approx(1.0)


def test_analyzer_score_by_hand():
    ouster = np.array([[0.0, 5.0, 0], [0.0, 6.0, 0]])
    zed = np.array([[0.3, 5.0, 0], [0.0, 6.4, 0], [0.0, 9.0, 0]])  # nearest: 0.3, 0.4, 3.0
    assert analyzer_score(zed, ouster) == pytest.approx(0.0)  # 1 - 3.7 / 3 floors at 0
    assert analyzer_score(zed[:2], ouster) == pytest.approx(1 - 0.35)
    assert analyzer_score(np.empty((0, 3)), ouster) is None


def frames_with_offsets(offsets, ouster_lateral=0.2):
    lines = []
    for k, offset in enumerate(offsets):
        recorded_s = 100.0 + k * 0.1
        lines.append(frame(ouster_lateral, sensor='ouster', stamp=1.0 + k * 0.1, recorded_s=recorded_s + 0.012))
        lines.append(frame(ouster_lateral - offset, sensor='zed', stamp=50.0 + k * 0.1, recorded_s=recorded_s + 0.040))
    return lines


def test_summary_statistics_on_known_frames():
    offsets = [0.01, -0.02, 0.03, 0.05, -0.10, 0.0]
    summary = agreement_summary(frames_with_offsets(offsets))
    scores = 1 - np.abs(offsets)
    assert summary['frames'] == 6
    assert summary['mean'] == pytest.approx(scores.mean())
    assert summary['std'] == pytest.approx(scores.std())
    assert summary['median'] == pytest.approx(np.median(scores))
    assert (summary['min'], summary['max']) == (pytest.approx(0.90), pytest.approx(1.0))
    assert [f['score'] for f in summary['worst']] == pytest.approx([0.90, 0.95, 0.97])
    assert [f['score'] for f in summary['best']] == pytest.approx([1.0, 0.99, 0.98])
    assert summary['worst'][0]['time'] == pytest.approx(0.4 + 0.012 - 0.012)
    assert summary['lateral_position']['ouster'] == {'mean': pytest.approx(0.2), 'std': pytest.approx(0.0)}
    assert summary['lateral_position']['zed']['mean'] == pytest.approx(0.2 - np.mean(offsets))
    for band in ('4-6 m', '6-8 m', '8-10 m'):
        assert summary['bands'][band]['mean'] == pytest.approx(scores.mean())


def test_pairing_is_by_recording_time_not_stamps():
    # the ZED stamps above are 49 s off the Ouster's (another clock); recording times pair them
    lines = frames_with_offsets([0.0] * 4)
    lines.append(frame(0.0, sensor='zed', stamp=60.0, recorded_s=200.0))  # recorded far from any Ouster frame
    assert agreement_summary(lines)['frames'] == 4


def test_truth_summary_by_hand():
    truth = np.column_stack([np.zeros(60), np.linspace(3, 11, 60), np.zeros(60)])
    lines = [frame([0.01, -0.01, 0.02, -0.02, 0.03, -0.03], truth=truth)]
    row = truth_summary(lines)['ouster']
    assert row['rmse'] == pytest.approx(np.sqrt(np.mean(np.square([0.01, 0.01, 0.02, 0.02, 0.03, 0.03]))))
    assert row['bias'] == pytest.approx(0.0, abs=1e-12) and row['max'] == pytest.approx(0.03)
    assert row['bands']['8-10 m']['rmse'] == pytest.approx(0.03)


def test_error_summary_counts_the_points_over_the_bound():
    # two frames of 100 errors each, all within 5.5 cm but two set to 6.5 and -7.5 cm
    errors = [np.arange(100) * 0.0005 + 0.005, -np.arange(100) * 0.0005]
    errors[0][[60, 70]] = [0.065, -0.075]
    summary = error_summary(errors, 3)
    assert summary['points'] == 200 and summary['over_bound'] == 2 and summary['bound'] == pytest.approx(0.06)
    assert summary['p99'] == pytest.approx(np.percentile(np.abs(np.concatenate(errors)), 99))
    assert summary['max'] == pytest.approx(0.075) and summary['frames_with_line'] == pytest.approx(2 / 3)
    assert error_summary(errors, 2, bound=0.09)['over_bound'] == 0
    assert error_summary([np.array([np.nan])], 1)['over_bound'] == 0


def test_simulated_slice_truth_error(slices):
    # The straight slice: the paper's settings against the defaults and the row ground line.
    bag = Path(slices['db3']['path'])
    paper = truth_summary(bag_lines(bag, DetectorSettings.paper()))
    for settings in (DetectorSettings(), DetectorSettings(stereo_ground_model='row_line')):  # defaults; row lines for both
        better = truth_summary(bag_lines(bag, settings))
        assert better['ouster']['frames_with_line'] == 1.0 and better['zed']['frames_with_line'] == 1.0
        assert better['ouster']['rmse'] <= 0.02 and better['zed']['rmse'] <= 0.03, better  # the targets
        assert better['ouster']['max'] <= 0.06 and better['zed']['max'] <= 0.06, better  # (measured: 3.0 / 2.7 cm)
        assert better['ouster']['rmse'] < paper['ouster']['rmse'] and better['zed']['rmse'] < paper['zed']['rmse']


def test_real_frames_reach_the_papers_score(slices):
    lines = bag_lines(Path(slices['real']['path']), DetectorSettings())
    summary = agreement_summary(lines)
    assert summary['frames'] == 19 and summary['mean'] >= 0.97  # the paper: 0.965 +- 0.021
    # the real windrow, about 0.4 m high (the frames' README), is as regular along the row as the
    # simulator's regular windrows (8 % section variation; they read 6.5-7.4 %): measured 3.8 / 2.3 %.
    # The ZED reads the crest lower: its stereo smoothing rounds it off.
    section = section_summary(lines)
    assert section['ouster']['crest_height'] == pytest.approx(0.41, abs=0.03), section
    assert section['zed']['crest_height'] == pytest.approx(0.36, abs=0.03), section
    assert section['ouster']['crest_variation'] < 0.06 and section['zed']['crest_variation'] < 0.06, section


def test_crest_variation_by_hand():
    forward = np.array(ROWS)
    # no trend (symmetric about the middle): RMS about the mean 0.018856 of mean 0.41333
    assert crest_variation(forward, np.array([0.44, 0.4, 0.4, 0.4, 0.4, 0.44])) == pytest.approx(0.045620, rel=1e-4)
    # a crest falling steadily with range is no variation; an alternating one about its trend is
    falling = 0.5 - 0.02 * forward
    assert crest_variation(forward, falling) == pytest.approx(0.0, abs=1e-12)
    zigzag = falling + 0.01 * np.array([1, -1, 1, -1, 1, -1])
    trend = np.polyval(np.polyfit(forward, zigzag, 1), forward)
    assert crest_variation(forward, zigzag) == pytest.approx(np.sqrt(np.mean((zigzag - trend) ** 2)) / zigzag.mean())
    assert 0.025 < crest_variation(forward, zigzag) < 0.03  # about 0.01 / 0.36
    # rows without a crest do not count; under four rows with one there is no figure
    assert crest_variation(forward, np.array([0.44, np.nan, 0.4, 0.4, 0.4, 0.44])) is not None
    assert crest_variation(forward[:3], np.array([0.4, 0.5, 0.4])) is None
    assert crest_variation(forward, np.array([0.4, np.nan, np.nan, np.nan, 0.4, 0.4])) is None


def test_section_summary_by_hand():
    regular = np.array([0.44, 0.4, 0.4, 0.4, 0.4, 0.44])
    lines = [replace(frame(0.0, stamp=t), crest=regular * scale) for t, scale in ((0.0, 1.0), (0.1, 1.5), (0.2, 0.5))]
    lines += [replace(frame(0.0, forward=(4.5, 5.5), stamp=0.3), crest=np.array([0.4, 0.4])),  # too few rows
              frame(0.0, stamp=0.4),  # made without crests (a version before them)
              replace(frame(0.0, sensor='zed'), crest=np.array([0.3, 0.3, 0.3, 0.36, 0.3, 0.3]))]
    section = section_summary(lines)
    # the variation is a share of the crest, so scaling a frame's crests leaves it as it was
    assert section['ouster']['frames'] == 3 and section['ouster']['crest_height'] == pytest.approx(0.41333, abs=1e-5)
    assert section['ouster']['crest_variation'] == pytest.approx(0.045620, rel=1e-4)
    assert section['ouster']['crest_variation_p10_p90'] == pytest.approx([0.045620] * 2, rel=1e-4)
    assert section['zed']['frames'] == 1 and section['zed']['crest_height'] == pytest.approx(0.31)
    assert section_summary([frame(0.0)]) == {}
    # a band keeps each row's crest with it
    assert lines[0].in_band(8.0, 10.0).crest == pytest.approx([0.4, 0.44])


@pytest.mark.slow  # a long simulated drive rendered frame by frame
def test_section_tells_an_irregular_windrow_from_a_regular_one(slices, tmp_path):
    from windrow_centerline.sim.scenarios import build  # noqa: PLC0415
    from windrow_centerline.sim.slices import SliceOptions, write_scenario_slice  # noqa: PLC0415

    # The same seed's windrow, its section varying 8 % RMS (straight) and 25 % (irregular_stress), the
    # crest read per 1 m row over 4-10 m: measured 8.3 / 7.8 % and 26.2 / 25.3 % (Ouster / ZED),
    # seeds 3-7 gave 6-8 % and 15-32 %. Bounds: within half the scenario's figure of it.
    regular = section_summary(bag_lines(Path(slices['db3']['path']), DetectorSettings()))
    bag = tmp_path / 'irregular'
    write_scenario_slice(bag, build('irregular_stress', 1.2, 3), 3, 'db3', options=SliceOptions(ouster_columns=512))
    irregular = section_summary(bag_lines(bag, DetectorSettings()))
    for sensor in ('ouster', 'zed'):
        assert 0.04 < regular[sensor]['crest_variation'] < 0.12, regular
        assert 0.125 < irregular[sensor]['crest_variation'] < 0.375, irregular
        assert irregular[sensor]['crest_height'] == pytest.approx(regular[sensor]['crest_height'], rel=0.15)












def test_rows_in_shadow_are_counted_per_sensor():
    # three Ouster clouds (one without a line) and one ZED cloud; 2 of the Ouster's 8 rows in shadow
    lines = [FrameLine(sensor='ouster', stamp=0.0, recorded_s=0.0, line=line(0.0), rows=np.arange(6), truth=None,
                       shadowed=np.array([0, 1, 0, 0, 0, 1], bool)),
             FrameLine(sensor='ouster', stamp=0.1, recorded_s=0.1, line=line(0.0, (4.5, 5.5)), rows=np.arange(2),
                       truth=None, shadowed=np.zeros(2, bool)),
             FrameLine(sensor='ouster', stamp=0.2, recorded_s=0.2, line=np.empty((0, 3)), rows=np.empty(0, np.int64),
                       truth=None, shadowed=np.zeros(0, bool)),
             frame(0.0, sensor='zed', recorded_s=0.01)]  # made without the flags: none counted
    rows = rows_summary(lines)
    assert rows['ouster'] == {'frames': 3, 'frames_with_line': 2, 'rows': 8, 'rows_in_shadow': 2}
    assert rows['zed'] == {'frames': 1, 'frames_with_line': 1, 'rows': 6, 'rows_in_shadow': 0}
    assert agreement_summary(lines)['rows'] == rows
    # a band keeps each row's flag with it
    assert int(np.count_nonzero(lines[0].in_band(8.0, 10.0).shadowed)) == 1




def test_target_verdict_by_hand():
    # RMSE 1.9 / 2.5 cm, p99 3.5 / 4.5 cm; the second has one point over 6 cm within 4-8 m (and one
    # beyond, which no target bounds); a scenario without a line misses all
    figures = {'straight': {'rmse': 0.019, 'p99': 0.035, 'points': 100, 'over_bound': 0,
                            'bound_band': {'over_bound': 0, 'points': 70}},
               'irregular': {'rmse': 0.025, 'p99': 0.045, 'points': 100, 'over_bound': 2,
                             'bound_band': {'over_bound': 1, 'points': 70}},
               'end': {'rmse': float('nan'), 'p99': float('nan'), 'points': 0, 'over_bound': 0}}
    lidar = target_verdict(figures, stereo=False)
    assert lidar['rmse_bound'] == pytest.approx(0.02) and lidar['p99_bound'] == pytest.approx(0.04)
    assert lidar['scenarios'] == 3 and lidar['max_band'] == [4.0, 8.0]
    assert lidar['rmse_met'] == lidar['p99_met'] == lidar['max_met'] == ['straight']
    assert list(lidar['rmse_missed']) == list(lidar['p99_missed']) == ['irregular', 'end']
    assert lidar['rmse_missed']['irregular'] == pytest.approx(0.025)
    assert lidar['p99_missed']['irregular'] == pytest.approx(0.045)
    assert lidar['max_missed'] == {'irregular': 1, 'end': 0}
    stereo = target_verdict(figures, stereo=True)  # 3 cm and 5 cm: the second meets both
    assert stereo['rmse_met'] == stereo['p99_met'] == ['straight', 'irregular']
    assert list(stereo['rmse_missed']) == ['end'] and stereo['max_missed'] == lidar['max_missed']
    assert lidar['rmse_spread'] == {}  # the summaries have none: nothing to show


def test_frame_errors_bound_the_maximum_within_4_to_8_m():
    frames = FrameErrors()
    truth = np.array([[0.0, 0.0, 0.0], [0.0, 20.0, 0.0]])
    # 7 cm off at 9 m (beyond the bound's band), 6.5 cm at 7.5 m (within it), the rest 1 cm
    line = np.array([[0.01, 4.5, 0.0], [0.01, 5.5, 0.0], [0.065, 7.5, 0.0], [0.07, 9.0, 0.0]])
    frames.add(line, truth)
    summary = frames.summary(1)
    assert summary['over_bound'] == 2 and summary['max'] == pytest.approx(0.07)
    assert summary['bound_band']['over_bound'] == 1 and summary['bound_band']['points'] == 3
    assert summary['bound_band']['max'] == pytest.approx(0.065)


def test_seed_spread_by_hand():
    # Two seeds: drawn again with replacement a draw holds seed 0 twice, seed 1 twice or one each,
    # so the middle 90 % of the RMSE runs from seed 0's alone to seed 1's alone.
    squares = seed_squares([[np.array([0.01, -0.01]), np.array([np.nan, 0.02])], [np.array([0.04]), np.array([])]])
    np.testing.assert_allclose(squares, [[6e-4, 3], [16e-4, 1]])
    low, high = rmse_spread(squares)
    assert low == pytest.approx(np.sqrt(6e-4 / 3)) and high == pytest.approx(0.04)
    assert all(np.isnan(rmse_spread(squares[:1])))  # one seed: nothing to draw from
    # paired: a 2 / 4 cm candidate against a 1 / 1 cm reference, one point per seed; the draws
    # give 1 cm (seed 0 twice), sqrt(10) - 1 cm (one each) and 3 cm (seed 1 twice)
    candidate, reference = np.array([[4e-4, 1], [16e-4, 1]]), np.array([[1e-4, 1], [1e-4, 1]])
    compared = rmse_difference(candidate, reference)
    assert compared['difference'] == pytest.approx(np.sqrt(10e-4) - 0.01)
    assert compared['spread'] == pytest.approx([0.01, 0.03])
    same = rmse_difference(reference, reference)
    assert same['difference'] == 0.0 and same['spread'] == [0.0, 0.0]








def test_drops_the_node_counted_are_accounted_for():
    from windrow_centerline.evaluation.hil import unaccounted_drops  # noqa: PLC0415

    def report(dropped: int, counted: int | None) -> dict:
        return {'ouster': {'dropped': 0, 'counted_lost_by_node': 0},
                'zed': {'dropped': dropped, 'counted_lost_by_node': counted}}
    assert unaccounted_drops(report(5, 5)) == {} and unaccounted_drops(report(0, None)) == {}
    assert unaccounted_drops(report(5, 3)) == {'zed': 2}
    assert unaccounted_drops(report(5, None)) == {'zed': 5}  # a node that cannot say (Humble) explains none


