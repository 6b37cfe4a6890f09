"""SensorMonitor: one sensor's stream figures and the level its diagnostics report (no node)."""

from __future__ import annotations

import pytest

from windrow_centerline.ros.monitor import ERROR, NOT_AVAILABLE, OK, STALE, WARN, SensorMonitor


def fed(clouds: int, period: float = 0.1, **fields) -> SensorMonitor:
    """A monitor that saw ``clouds`` clouds every ``period`` s from t = 0, each processed with 12 rows."""
    monitor = SensorMonitor(**fields)
    for k in range(clouds):
        monitor.on_input(k * period)
        monitor.on_processed(5.0, 1000, 12, stages={'grid': 1.0})
    return monitor


def test_the_rate_is_over_the_window_and_zero_once_stale():
    monitor = fed(30, window=10)
    assert monitor.input_rate(2.95) == pytest.approx(10.0)
    assert len(monitor.arrivals) == 10  # the window, not every cloud
    assert monitor.input_rate(2.9 + monitor.stale_after + 0.01) == 0.0
    assert SensorMonitor().input_rate(0.0) == 0.0 and fed(1).input_rate(0.0) == 0.0


def test_sequence_gaps_are_clouds_lost_and_a_restart_counts_from_one():
    monitor = SensorMonitor()
    for sequence in (1, 2, 5, 6, 1, 2):
        monitor.on_sequence(sequence)
    assert (monitor.lost, monitor.publisher_restarts) == (2, 1)
    monitor.on_sequence(None)  # Humble: no message info
    monitor.on_sequence(0)
    assert (monitor.lost, monitor.publisher_restarts, monitor.last_sequence) == (2, 1, 2)


def test_repeated_and_backward_stamps_are_counted_with_the_largest_jump():
    monitor = SensorMonitor()
    for stamp in (1.0, 1.1, 1.1, 0.6, 0.9, 0.8):
        monitor.on_stamp(stamp)
    assert (monitor.stamps_repeated, monitor.stamps_backwards) == (1, 2)
    assert monitor.largest_jump_back == pytest.approx(0.5)


def test_the_message_info_gives_transport_and_wait():
    monitor = SensorMonitor()
    info = {'publication_sequence_number': 3, 'source_timestamp': 1_000_000, 'received_timestamp': 3_000_000}
    monitor.on_arrival(0.0, info, called_ns=7_000_000)
    assert list(monitor.transport_ms) == [2.0] and list(monitor.wait_ms) == [4.0] and monitor.last_sequence == 3
    _, _, values = monitor.status(0.0)
    assert values['transport_ms_mean'] == '2.000' and values['wait_ms_mean'] == '4.000'


def test_without_message_info_those_figures_say_so():
    monitor = fed(3, message_info=False)
    _, _, values = monitor.status(0.2)
    assert values['messages_lost'] == values['publisher_restarts'] == values['wait_ms_mean'] == NOT_AVAILABLE


def test_levels_from_stale_to_ok():
    assert SensorMonitor().status(0.0)[:2] == (STALE, 'no input yet')
    level, text, values = fed(5).status(0.4)
    assert (level, text) == (OK, '12 rows')
    assert values['stage_ms_grid'] == '1.000' and values['processing_ms_mean'] == '5.000'
    assert values['filter'] == 'off'
    level, text, _ = fed(5).status(10.0)
    assert level == STALE and text == 'no input for 9.6 s'


def test_every_message_rejected_is_an_error_some_a_warning():
    monitor = SensorMonitor()
    monitor.on_input(0.0)
    monitor.on_rejected('malformed', 'row_step 12 < width * point_step 16')
    assert monitor.status(0.0)[:2] == (ERROR, 'every message rejected: row_step 12 < width * point_step 16')
    monitor.on_input(0.1)
    monitor.on_processed(5.0, 1000, 12)
    level, text, values = monitor.status(0.1)
    assert level == WARN and text.startswith('1 messages rejected') and values['rejected_malformed'] == '1'


def test_lost_clouds_warn_once_per_report():
    monitor = fed(3)
    monitor.on_sequence(1)
    monitor.on_sequence(4)
    level, text, _ = monitor.status(0.2)
    assert level == WARN and text.startswith('2 clouds lost before processing since the last report (2 in all)')
    assert monitor.status(0.2)[0] == OK  # reported: the next status is about what is new


def test_no_rows_is_a_warning():
    monitor = SensorMonitor()
    monitor.on_input(0.0)
    monitor.on_processed(5.0, 1000, 0)
    assert monitor.status(0.0)[:2] == (WARN, 'no windrow in the grid')
