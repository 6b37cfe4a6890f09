"""Per-sensor health figures for diagnostics: input rate, processing time, rejections."""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Any, Sequence

# What a figure reads where rclpy does not give what it needs (Humble: no message info).
NOT_AVAILABLE = 'not available on this distribution'
# Level names match diagnostic_msgs/DiagnosticStatus (OK=0, WARN=1, ERROR=2, STALE=3).
OK, WARN, ERROR, STALE = 0, 1, 2, 3


@dataclass
class SensorMonitor:
    """Rolling figures of one sensor's stream; times are seconds of the node's ROS clock (sim time
    under use_sim_time: a simulation run slower than real time shows the rates it simulates)."""

    window: int = 100
    stale_after: float = 2.0
    arrivals: deque = field(default_factory=deque)
    processing_ms: deque = field(default_factory=deque)
    processing_total_ms: float = 0.0  # every processed cloud's callback, summed
    received: int = 0
    processed: int = 0
    rejected: Counter = field(default_factory=Counter)
    last_rejection: str = ''
    points_in_grid: int = 0
    rows_found: int = 0
    rows_in_shadow: int = 0  # of those, rows the fit gives (detector.shadowed_rows)
    row_sigma: tuple = ()  # the last centerline's sigma per row [m] (as ~/<sensor>/row_sigma)
    ground: str = ''  # the ground model the last cloud was detected with (and whether one was lent)
    filtered: Any = None  # what the cloud filter took of the last cloud (FilterCounts), None: no filter
    stage_ms: dict = field(default_factory=dict)  # stage -> deque of recent milliseconds
    lost: int = 0  # clouds the publisher sent that never reached the callback (sequence gaps)
    lost_reported: int = 0
    last_sequence: int | None = None
    publisher_restarts: int = 0
    last_stamp: float | None = None
    stamps_repeated: int = 0
    stamps_backwards: int = 0
    largest_jump_back: float = 0.0
    transport_ms: deque = field(default_factory=deque)
    wait_ms: deque = field(default_factory=deque)  # from arrival at the node to the callback's start
    message_info: bool = True  # whether rclpy hands the callback the publisher's sequence and times

    def _push(self, queue: deque, value: float) -> None:
        queue.append(value)
        if len(queue) > self.window:
            queue.popleft()

    def on_input(self, now: float) -> None:
        self.received += 1
        self._push(self.arrivals, now)

    def on_sequence(self, sequence: int | None) -> None:
        """The publisher's sequence number of a received cloud: a gap is clouds lost on the way
        (transport, or the queue overflowing while the node was busy)."""
        if sequence is None or sequence <= 0:
            return
        if self.last_sequence is not None:
            if sequence > self.last_sequence + 1:
                self.lost += sequence - self.last_sequence - 1
            elif sequence <= self.last_sequence:
                self.publisher_restarts += 1  # a restarted driver (or a second publisher) counts from 1
        self.last_sequence = sequence

    def on_stamp(self, stamp: float) -> None:
        if self.last_stamp is not None:
            if stamp == self.last_stamp:
                self.stamps_repeated += 1
            elif stamp < self.last_stamp:
                self.stamps_backwards += 1
                self.largest_jump_back = max(self.largest_jump_back, self.last_stamp - stamp)
        self.last_stamp = stamp

    def on_arrival(self, now: float, info: dict | None, called_ns: int) -> None:
        """A cloud's callback started at ``now`` [s of ROS time] (``called_ns``: the wall clock of rclpy's message
        ``info``, None on Humble): its sequence number, transport and wait."""
        self.on_input(now)
        if not info:
            return
        self.on_sequence(info.get('publication_sequence_number'))
        if info.get('source_timestamp') and info.get('received_timestamp'):
            self.on_transport((info['received_timestamp'] - info['source_timestamp']) * 1e-6)
            self.on_wait((called_ns - info['received_timestamp']) * 1e-6)

    def on_transport(self, milliseconds: float) -> None:
        self._push(self.transport_ms, milliseconds)

    def on_wait(self, milliseconds: float) -> None:
        """How long a cloud waited between arriving at the node and its callback: rclpy taking it
        into Python, and any cloud processed before it."""
        self._push(self.wait_ms, milliseconds)

    def on_processed(self, elapsed_ms: float, points_in_grid: int, rows_found: int,
                     stages: dict[str, float] | None = None, rows_in_shadow: int = 0,
                     row_sigma: Sequence[float] = (), filtered: Any = None) -> None:
        """One cloud processed; ``row_sigma``: its centerline's sigma per row [m], near to far;
        ``filtered``: what the cloud filter took of it (detection.cloud_filter.FilterCounts, None: off)."""
        self.processed += 1
        self.filtered = filtered
        self.row_sigma = tuple(row_sigma)
        self._push(self.processing_ms, elapsed_ms)
        self.processing_total_ms += elapsed_ms
        for stage, ms in (stages or {}).items():
            self._push(self.stage_ms.setdefault(stage, deque()), ms)
        self.points_in_grid = points_in_grid
        self.rows_found = rows_found
        self.rows_in_shadow = rows_in_shadow

    def on_rejected(self, reason: str, text: str) -> None:
        self.rejected[reason] += 1
        self.last_rejection = text

    def input_rate(self, now: float) -> float:
        """Messages per second over the recent window; 0 once the stream is stale."""
        if not self.arrivals or now - self.arrivals[-1] > self.stale_after:
            return 0.0
        if len(self.arrivals) < 2:
            return 0.0
        span = self.arrivals[-1] - self.arrivals[0]
        return (len(self.arrivals) - 1) / span if span > 0 else 0.0

    def _filter_values(self) -> dict[str, str]:
        """The last cloud's filter: the share of the points near the grid it removed, and per step."""
        counts = self.filtered
        if counts is None:
            return {'filter': 'off'}
        if counts.came_filtered:
            return {'filter': 'on, left as it came (every point near the grid at full alpha: filtered before)',
                    'filter_points_near_grid': str(counts.near_grid), 'filter_removed_share': '0.000'}
        return {'filter': 'on', 'filter_points_near_grid': str(counts.near_grid),
                'filter_removed_share': f'{counts.removed_share:.3f}', 'filter_removed_alpha': str(counts.alpha),
                'filter_removed_range': str(counts.range), 'filter_removed_isolated': str(counts.isolated)}

    def status(self, now: float) -> tuple[int, str, dict[str, str]]:
        """(level, message, key/values) for one DiagnosticStatus."""
        times = list(self.processing_ms)
        values = {
            'input_rate_hz': f'{self.input_rate(now):.2f}',
            'processing_ms_mean': f'{sum(times) / len(times):.3f}' if times else 'nan',
            'processing_ms_max': f'{max(times):.3f}' if times else 'nan',
            'points_in_grid': str(self.points_in_grid),
            'rows_found': str(self.rows_found),
            'rows_in_shadow': str(self.rows_in_shadow),
            'row_sigma_m': ' '.join(f'{v:.4f}' for v in self.row_sigma),
            'ground_model': self.ground,
            **self._filter_values(),
            'messages_received': str(self.received),
            'messages_processed': str(self.processed),
            'messages_rejected': str(sum(self.rejected.values())),
        }
        unknown = None if self.message_info else NOT_AVAILABLE
        values.update({
            'messages_lost': unknown or str(self.lost),
            'publisher_restarts': unknown or str(self.publisher_restarts),
            'stamps_repeated': str(self.stamps_repeated),
            'stamps_backwards': str(self.stamps_backwards),
            'largest_stamp_jump_back_s': f'{self.largest_jump_back:.3f}',
        })
        for key, recent in (('transport_ms_mean', self.transport_ms), ('wait_ms_mean', self.wait_ms)):
            if unknown:
                values[key] = unknown
            elif recent:
                values[key] = f'{sum(recent) / len(recent):.3f}'
        for stage, recent in self.stage_ms.items():
            values[f'stage_ms_{stage}'] = f'{sum(recent) / len(recent):.3f}'
        for reason, count in sorted(self.rejected.items()):
            values[f'rejected_{reason}'] = str(count)
        if self.last_rejection:
            values['last_rejection'] = self.last_rejection
        if not self.arrivals:
            return STALE, 'no input yet', values
        if now - self.arrivals[-1] > self.stale_after:
            return STALE, f'no input for {now - self.arrivals[-1]:.1f} s', values
        if self.processed == 0 and self.rejected:
            return ERROR, f'every message rejected: {self.last_rejection}', values
        newly_lost, self.lost_reported = self.lost - self.lost_reported, self.lost
        if newly_lost:
            return WARN, (f'{newly_lost} clouds lost before processing since the last report '
                          f'({self.lost} in all): the input comes faster than the node takes it'), values
        if self.rejected:
            return WARN, f'{sum(self.rejected.values())} messages rejected, last: {self.last_rejection}', values
        if self.rows_found == 0:
            return WARN, 'no windrow in the grid', values
        return OK, f'{self.rows_found} rows', values
