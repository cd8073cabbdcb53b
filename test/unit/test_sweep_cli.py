"""``hosm sweep`` end to end: the table, the figure, the worst cases, and refusals before any run."""

from __future__ import annotations

import pytest

from hosm_ros.cli import main
from hosm_ros.sweep import table


def test_a_grid_sweep_writes_its_table_and_map_and_prints_the_worst_cases(tmp_path, capsys):
    out, figure = tmp_path / 'grid.csv', tmp_path / 'map.png'
    code = main.main(['sweep', 'motor_position', '--grid', 'controller:lam=0.3,0.6', '--grid', 'plant:b3=-10%:10%:2',
                      '--duration', '0.3', '--out', str(out), '--figure', str(figure), '--metric', 'settling_time',
                      '--workers', '1', '--chunk', '3'])
    text = capsys.readouterr().out
    assert code == 0
    assert 'hosm sweep motor_position: 4 runs on 1 local process(es)' in text
    assert f'table: {out}' in text and f'figure: {figure}' in text
    assert 'theta.settling_time' in text and 'converged:' in text
    back = table.read(out).to_pydict()
    assert back['run'] == [0, 1, 2, 3] and back['controller:lam'] == [0.3, 0.3, 0.6, 0.6]
    assert len(set(back['motor_plant:b3'])) == 2
    assert all(s.startswith('--set motor_plant:duration=0.3 --set motor_plant:b3=') and ' --set controller:lam=' in s
               for s in back['set'])
    assert figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_monte_carlo_sweep_draws_its_histograms(tmp_path, capsys):
    out, figure = tmp_path / 'mc.parquet', tmp_path / 'mc.png'
    code = main.main(['sweep', 'motor_position', '--vary', 'plant:load_torque=normal:0:5', '-n', '3', '--seed', '4',
                      '--duration', '0.2', '--out', str(out), '--figure', str(figure), '--workers', '1'])
    assert code == 0
    back = table.read(out).to_pydict()
    assert back['draw'] == [0, 1, 2] and len(set(back['motor_plant:load_torque'])) == 3
    assert figure.is_file()
    assert 'converged:' in capsys.readouterr().out


@pytest.mark.parametrize(('argv', 'says'), [
    (['--grid', 'controller:uo=0.3,0.4'], "no parameter 'uo' (did you mean 'u0'?)"),
    (['--grid', 'motor:b3=1,2'], "has no node 'motor'"),
    (['--grid', 'controller:lam=0.05:0.5:4'], 'run 0 (controller:lam=0.05) is refused: lam > u0'),
    (['--vary', 'controller:lam=uniform:0.3:0.5', '-n', '0'], '-n must be at least 1 draw, not 0'),
    (['--grid', 'controller:lam=0.3..0.5'], "is not a number"),
    (['--grid', 'plant:integrator=rk4,rk5'], "integrator must be one of rk4, euler, not 'rk5'"),
    (['--grid', 'controller:lam=0.3,0.5', '--out', 'table.xlsx'], 'the table is .parquet or .csv'),
    (['--grid', 'controller:lam=0.3,0.5', '--metric', 'iea'], "--metric 'iea' is no figure of merit"),
    (['--grid', 'controller:lam=0.3,0.5', '--workers', '0'], '--workers must be at least 1'),
    (['--grid', 'controller:lam=0.3,0.5', '--scheduler', 'bogus://x:1'], "unknown address scheme 'bogus'"),
    (['--set', 'controller:lam=0.1'], 'with these --set values cannot run: lam > u0'),
])
def test_bad_specifications_are_refused_in_one_line_before_any_run(tmp_path, capsys, monkeypatch, argv, says):
    monkeypatch.chdir(tmp_path)
    code = main.main(['sweep', 'motor_position', *argv])
    captured = capsys.readouterr()
    assert code == 1
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('hosm sweep: error: ') and says in lines[0]
    assert 'runs on' not in captured.out
    assert list(tmp_path.iterdir()) == []


def test_an_unknown_scenario_is_refused_with_close_matches(capsys):
    assert main.main(['sweep', 'motor_positon', '--grid', 'controller:lam=0.3,0.5']) == 1
    assert "no scenario 'motor_positon' (did you mean 'motor_position'" in capsys.readouterr().err


def test_a_scenario_file_outside_the_suite_is_swept_by_its_path(tmp_path, capsys, monkeypatch):
    from hosm_ros import offline
    source = offline.params_dir() / 'scenarios' / 'motor_position.yaml'
    (tmp_path / 'mine.yaml').write_text(source.read_text(encoding='utf-8'), encoding='utf-8')
    monkeypatch.chdir(tmp_path)
    code = main.main(['sweep', 'mine.yaml', '--grid', 'controller:k=0.3,0.5', '--duration', '0.1', '--workers', '2',
                      '--chunk', '1', '--out', 'mine.csv'])
    assert code == 0, capsys.readouterr().err
    assert table.read(tmp_path / 'mine.csv').to_pydict()['controller:k'] == [0.3, 0.5]
