"""``run_scenario`` from the command line: results files, summary, and refused input."""

import json
from pathlib import Path

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.offline.sampled_loop import COLUMNS, Scenario, simulate
from direct_str_ros.tools.results import read_csv
from direct_str_ros.tools.scenario import main
import pytest


def test_short_run_writes_csv_plot_and_summary(tmp_path, capsys):
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    rate_hz: 200.0\n'
                      'lockstep_clock:\n  ros__parameters:\n    duration: 1.5\n'
                      'controller:\n  ros__parameters:\n    gamma_y: 3.0\n')
    assert main(['--params-file', str(params), '--output-dir', str(tmp_path / 'out'),
                 '--rms-from', '0.5']) == 0
    out = capsys.readouterr()
    assert 'RMS tracking error for t >= 0.5 s: ' in out.out
    assert 'k_y* = -0.750000, k_r* = 1.250000' in out.out
    assert '[run_scenario] t = ' in out.err  # progress
    columns = read_csv(tmp_path / 'out' / 'results.csv')
    assert tuple(columns) == COLUMNS
    offline = simulate(Scenario(rate_hz=200.0, duration=1.5, law=AdaptiveLawConfig(gamma_y=3.0)))
    assert (columns['gain_y'] == offline['gain_y']).all()
    assert (tmp_path / 'out' / 'results.png').stat().st_size > 10000
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert summary['samples'] == 300
    assert summary['rate_hz'] == 200.0
    assert summary['final_gain_y'] == offline['gain_y'][-1]
    assert summary['ideal_gains'][1] == {'from': 20.0, 'to': None, 'gain_y': -0.625,
                                         'gain_r': 1.875}


@pytest.mark.parametrize('args, message', [
    (['--rate', '-5'], "'-5' must be a finite number > 0"),
    (['--duration', 'nan'], "'nan' must be a finite number"),
    (['--duration', '0'], "'0' must be a finite number > 0"),
    (['--rms-from', '-1'], "'-1' must be a finite number >= 0"),
    (['--rate', '1e9'], 'must be <= 100000'),
    # their period in nanoseconds and their tick count overflowed (a traceback)
    (['--rate', '1e-300'], "'1e-300' must be a finite number >= 1e-06"),
    (['--duration', '1e300'], "'1e300' must be <= 1e+09"),
])
def test_bad_command_line_is_refused(args, message, capsys):
    with pytest.raises(SystemExit) as caught:
        main(args)
    assert caught.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize('section, text, message', [
    ('lockstep_clock', 'duration: -1.0',
     "node 'lockstep_clock': parameter 'duration' = -1.0 is invalid: must be >= 0 (0 = no end)"),
    ('lockstep_clock', 'duration: 1.0e+300', "'duration' = 1e+300 is invalid: must be <= 1e+09"),
    ('/**', 'rate_hz: 1.0e-300', "'rate_hz' = 1e-300 is invalid: must be >= 1e-06"),
])
def test_a_files_clock_duration_or_rate_is_held_to_the_clocks_rules(
        tmp_path, capsys, section, text, message):
    # a negative duration was replaced by the default (a 40 s run, exit 0), the others
    # overflowed after a partial results file was made
    params = tmp_path / 'p.yaml'
    params.write_text(f'{section}:\n  ros__parameters:\n    {text}\n')
    assert main(['--params-file', str(params), '--output-dir', str(tmp_path / 'out')]) == 2
    error = capsys.readouterr().err
    assert error.startswith('run_scenario: error: node ') and message in error, error
    assert not (tmp_path / 'out').exists() or not any((tmp_path / 'out').iterdir())


@pytest.mark.parametrize('text, message', [
    ('plant:\n  ros__parameters:\n    schedule_b: [1.0, 0.0]\n', "'schedule_b'"),
    ('plant: [\n', 'not valid YAML'),
    ('plant:\n  ros__parameters:\n    rate_hz: 100.0\n'
     'controller:\n  ros__parameters:\n    rate_hz: 200.0\n', 'rate_hz differs'),
    ('/**:\n  ros__parameters:\n    colour: 1\n', "no node has the /** parameters ['colour']"),
])
def test_bad_parameter_file_is_refused_with_the_reason(tmp_path, capsys, text, message):
    params = tmp_path / 'bad.yaml'
    params.write_text(text)
    assert main(['--params-file', str(params), '--output-dir', str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / 'results.csv').exists()


def test_missing_parameter_file_is_refused(tmp_path, capsys):
    assert main(['--params-file', str(tmp_path / 'nope.yaml')]) == 2
    assert 'cannot read parameter file' in capsys.readouterr().err


ROBUSTNESS = Path(__file__).resolve().parents[1] / 'config'


@pytest.mark.parametrize('variant', [None, 'sigma', 'e_modification', 'projection',
                                     'dead_zone', 'normalization'])
def test_the_robustness_files_run_as_the_readme_shows(tmp_path, capsys, variant):
    files = ['--params-file', str(ROBUSTNESS / 'robustness_study.yaml')]
    if variant is not None:
        files += ['--params-file', str(ROBUSTNESS / 'robustness' / f'{variant}.yaml')]
    assert main([*files, '--duration', '0.5', '--output-dir', str(tmp_path), '--quiet',
                 '--no-plot']) == 0
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['ideal_gains'][0]['gain_y'] == -1.0  # Rohrs' plant 2/(s+1), model 3/(s+3)
    assert summary['samples'] == 250


def test_a_later_params_file_overrides_an_earlier_one(tmp_path):
    first = tmp_path / 'a.yaml'
    first.write_text('controller:\n  ros__parameters:\n    gamma_y: 3.0\n    gamma_r: 2.0\n')
    second = tmp_path / 'b.yaml'
    second.write_text('controller:\n  ros__parameters:\n    gamma_y: 0.5\n')
    out = tmp_path / 'out'
    assert main(['--params-file', str(first), '--params-file', str(second), '--rate', '200',
                 '--duration', '1', '--output-dir', str(out), '--quiet', '--no-plot']) == 0
    columns = read_csv(out / 'results.csv')
    offline = simulate(Scenario(rate_hz=200.0, duration=1.0,
                                law=AdaptiveLawConfig(gamma_y=0.5, gamma_r=2.0)))
    assert (columns['gain_y'] == offline['gain_y']).all()
    assert (columns['gain_r'] == offline['gain_r']).all()


def test_a_lossy_delayed_channel_is_a_result_with_its_losses_counted(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('plant:\n  ros__parameters:\n    measurement_delay: 5\n'
                      '    measurement_dropout: 0.3\n    noise_seed: 11\n')
    out = tmp_path / 'out'
    assert main(['--params-file', str(params), '--rate', '100', '--duration', '30',
                 '--output-dir', str(out), '--quiet', '--no-plot']) == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['diverged'] is False
    assert 700 < summary['lost_measurements'] < 1100  # 30% of 3000
    assert summary['rms_tracking_error'] is not None and summary['rms_tracking_error'] > 0
