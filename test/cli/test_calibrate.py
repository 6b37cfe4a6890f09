"""windrow_centerline_calibrate (cli/calibrate.py): a stereo mount corrected from a drive, written into the URDF."""

from __future__ import annotations

from pathlib import Path

import pytest

from windrow_centerline.cli import calibrate as calibrate_cli
from windrow_centerline.io.urdf import load_urdf, parse_urdf


@pytest.mark.slow
def test_the_command_writes_the_corrected_urdf_and_only_that_joint(slices, real_dir, tmp_path, capsys):
    bag, urdf = Path(slices['real']['path']), real_dir / 'vario700_sensorrig_kalibr.urdf'
    out = tmp_path / 'corrected.urdf'
    assert calibrate_cli.main([str(bag), '--urdf', str(urdf), '--out', str(out), '--json', str(tmp_path / 'c.json')]) == 0
    printed = capsys.readouterr().out
    assert "joint 'zed_left_camera_joint' given the corrected origin" in printed and 'after : agreement 0.99' in printed
    before, after = urdf.read_bytes().split(b'\n'), out.read_bytes().split(b'\n')
    changed = [i for i, (a, b) in enumerate(zip(before, after)) if a != b]
    assert len(before) == len(after) and len(changed) == 1 and b'<origin xyz=' in after[changed[0]]
    corrected = parse_urdf(out.read_text())
    assert set(corrected.frames()) == set(load_urdf(urdf).frames())
    # without --out: the origin to paste; never over its input
    assert calibrate_cli.main([str(bag), '--urdf', str(urdf)]) == 0
    assert '<origin xyz=' in capsys.readouterr().out
    assert calibrate_cli.main([str(bag), '--urdf', str(out), '--out', str(out)]) == 2
    assert 'is the URDF it reads' in capsys.readouterr().err
    assert calibrate_cli.main([str(tmp_path / 'no_bag')]) == 2
    assert 'does not exist' in capsys.readouterr().err
