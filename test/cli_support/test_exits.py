"""How a command refuses: its name and the reason on one line of stderr, exit code 2."""

from __future__ import annotations

from windrow_centerline.cli import params_files
from windrow_centerline.cli_support.exits import refuse


def test_a_refusal_names_the_command_and_the_reason(capsys):
    assert refuse('windrow_centerline_x', ValueError('the bag is truncated')) == 2
    assert capsys.readouterr().err == 'windrow_centerline_x: the bag is truncated\n'


def test_a_file_that_is_not_there_is_refused_not_a_traceback(tmp_path, capsys):
    missing = tmp_path / 'parameters.md'
    assert params_files.main(['--update-table', str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f'windrow_centerline_params: cannot read {missing}') and err.count('\n') == 1
    written = tmp_path / 'other.md'
    written.write_text('no table here\n')
    assert params_files.main(['--update-table', str(written)]) == 2
    assert written.read_text() == 'no table here\n'  # the input left as it was
    assert 'has no <!-- parameter table' in capsys.readouterr().err
