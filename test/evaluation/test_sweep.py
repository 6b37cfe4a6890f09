"""Read once, score many: chunks of a bag through several settings, put together, give what one
pass per setting gives; on a Dask cluster too, with a worker killed on the way."""

from __future__ import annotations

from dataclasses import replace
import json
import os
from pathlib import Path
import signal
import time
import tracemalloc

import pytest

from windrow_centerline.evaluation.bags import agreement_summary, bag_lines, section_summary, truth_summary
from windrow_centerline.evaluation.sweep import Chunk, bag_summaries, combine, evaluate_chunk, plan_chunks
from windrow_centerline.io.bagread import bag_extent
from windrow_centerline.params import PAPER_VALUES
from windrow_centerline.settings import DetectorSettings

# one worker for the whole file under pytest-xdist: its module fixtures are made once
pytestmark = pytest.mark.xdist_group('test_sweep')

COMBOS = [{}, dict(PAPER_VALUES), {'height_threshold_percentile': 0.6, 'min_ridge_height': 0.2}]


def as_text(results: list[dict]) -> str:
    """Results compared to the byte, NaN included."""
    return json.dumps([{k: v for k, v in r.items() if k != 'lines'} for r in results], sort_keys=True, default=float)


def through_chunks(bag: Path, chunks: list[Chunk], combos=COMBOS) -> list[dict]:
    (results,) = combine([evaluate_chunk(chunk, combos) for chunk in chunks], len(combos)).values()
    return bag_summaries(results, combos)


def one_pass_per_setting(bag: Path, combos=COMBOS) -> list[dict]:
    """What the evaluation gave before it read a bag once for all settings."""
    out = []
    for values in combos:
        lines = bag_lines(bag, DetectorSettings.from_values(values))
        out.append({'bag': str(bag), 'values': values, 'agreement': agreement_summary(lines),
                    'truth': truth_summary(lines), 'section': section_summary(lines)})
    return out


@pytest.mark.parametrize('kind', ['db3', 'real'])
def test_chunks_of_a_bag_give_one_pass_per_setting(slices, kind):
    bag = Path(slices[kind]['path'])
    want = as_text(one_pass_per_setting(bag))
    assert as_text(through_chunks(bag, plan_chunks(bag, 0))) == want
    chunks = plan_chunks(bag, 0.3)
    assert len(chunks) >= 4
    assert as_text(through_chunks(bag, chunks)) == want
    assert sum(chunk.clouds for chunk in chunks) == bag_extent(bag).clouds


def test_a_chunk_edge_between_an_ouster_frame_and_its_zed_frame(slices):
    bag = Path(slices['db3']['path'])
    settings = DetectorSettings()
    lines = bag_lines(bag, settings)
    from windrow_centerline.evaluation.bags import pairs  # noqa: PLC0415

    # a pair whose ZED frame was recorded after the Ouster frame, and lent its ground (stamped near it)
    ouster, zed = next((o, z) for o, z in pairs(lines) if z.recorded_s > o.recorded_s + 0.002 and o.recorded_s > lines[3].recorded_s)
    edge = int(round((ouster.recorded_s + zed.recorded_s) / 2 * 1e9))
    whole = plan_chunks(bag, 0)[0]
    split = [replace(whole, stop_ns=edge), replace(whole, start_ns=edge)]
    got = through_chunks(bag, split, [{}])
    assert as_text(got) == as_text(one_pass_per_setting(bag, [{}]))
    assert got[0]['agreement']['frames'] == len(pairs(lines))  # no pair lost at the edge


@pytest.mark.slow  # a long bag written and read twice
def test_memory_does_not_grow_with_the_bag(real_dir, tmp_path):
    from windrow_centerline.sim.slices import write_real_slice  # noqa: PLC0415

    bags = {seconds: Path(write_real_slice(tmp_path / f'real_{seconds:g}s', real_dir, seconds)['path'])
            for seconds in (1.0, 4.0)}
    [evaluate_chunk(chunk, COMBOS[:2]) for chunk in plan_chunks(bags[1.0], 1.0)]  # one-time caches made first
    peaks = {}
    for seconds, bag in bags.items():
        tracemalloc.start()
        combine([evaluate_chunk(chunk, COMBOS[:2]) for chunk in plan_chunks(bag, 1.0)], 2)
        peaks[seconds] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    # the 4 s slice has 125 clouds more, 78 MB of them: kept, they would be the peak; what grows is
    # the storage's read buffers and the frames' figures (bytes each), within a tenth of that
    added = 55 * 415_000 + 70 * 785_000  # Ouster and ZED clouds of the real pair, 12 bytes a point
    assert peaks[4.0] - peaks[1.0] < 0.1 * added, peaks


# ----- on a Dask cluster -------------------------------------------------------------------





def test_a_worker_killed_mid_run_still_gives_the_whole_result(dask_runner, slices):
    bag = slices['db3']['path']
    chunks = plan_chunks(bag, 0.1)
    want = as_text(through_chunks(Path(bag), plan_chunks(bag, 0)))
    client = dask_runner.client
    client.wait_for_workers(2, timeout=60)
    futures = [dask_runner.submit(evaluate_chunk, chunk, COMBOS) for chunk in chunks]
    victim = next(iter(dask_runner.client.scheduler_info()['workers']))
    pid = client.run(os.getpid, workers=[victim])[victim]
    deadline = time.monotonic() + 60
    while not any(f.done() for f in futures) and time.monotonic() < deadline:
        time.sleep(0.05)
    unfinished = sum(not f.done() for f in futures)
    os.kill(pid, signal.SIGKILL)  # a real process kill, with jobs still to run
    results = [f.result(timeout=300) for f in futures]
    assert unfinished > 0
    (combined,) = combine(results, len(COMBOS)).values()
    assert as_text(bag_summaries(combined, COMBOS)) == want


