"""windrow_centerline_make_slice (cli/make_slice.py): a simulated slice written as a bag."""

from __future__ import annotations

import pytest


@pytest.mark.slow  # simulates and writes slices
def test_make_slice_command(tmp_path):
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    command = [sys.executable, '-m', 'windrow_centerline.cli.make_slice',
               str(tmp_path / 'gaps'), '--scenario', 'gaps', '--seconds', '0.3', '--format', 'db3',
               '--ouster-columns', '512', '--speed-kmh', '12']
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert 'gaps, 0.3 s, 6 Ouster and 7 ZED clouds' in result.stdout
    again = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and 'exists already' in again.stderr
    # the windrow's irregularity set: named in the summary; out of range refused before anything is written
    milder = [*command[:3], str(tmp_path / 'milder'), *command[4:], '--meander', '0.03', '--section', '0.1']
    result = subprocess.run(milder, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and 'gaps, meander 0.03 m, section +-10 %, 0.3 s' in result.stdout, result.stderr
    wrong = [*command[:3], str(tmp_path / 'wrong'), *command[4:], '--section', '0.4']
    result = subprocess.run(wrong, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and 'section variation 0.4 is outside 0-0.35' in result.stderr
    assert not (tmp_path / 'wrong').exists()
