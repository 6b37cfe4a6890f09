"""windrow_centerline_guidance (cli/guidance_report.py): guidance figures on simulated drives, as a user runs it."""

from __future__ import annotations

import json

import pytest


@pytest.mark.slow  # a guidance drive rendered frame by frame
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
