"""sweep: every row is the run of its parameters; bad sweeps are refused before any run."""

import csv
import json
import math
from pathlib import Path
import re
import shlex
import subprocess
import sys

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.offline.sampled_loop import (
    COLUMNS, Scenario, scenario_from_parameters, simulate)
from direct_str_ros.tools import scenario as run_scenario
from direct_str_ros.tools.results import ResultsStream, summarize_columns
from direct_str_ros.tools.sweep import main, run_all
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def read_rows(directory):
    """Read sweep.csv as a list of dicts of strings."""
    with open(directory / 'sweep.csv', newline='', encoding='utf-8') as file:
        return list(csv.DictReader(file))


def number(text):
    """Return a CSV cell as a float, None for an empty cell."""
    return None if text == '' else float(text)


def test_each_grid_row_is_the_offline_run_of_its_parameters_with_any_number_of_jobs(tmp_path):
    args = ['--vary', 'controller.gamma_y=1:2:2', '--vary', 'measurement_delay=0,10,60',
            '--duration', '3', '--rate', '100', '--rms-from', '1', '--quiet']
    assert main(args + ['--jobs', '2', '--output-dir', str(tmp_path / 'two')]) == 0
    assert main(args + ['--jobs', '1', '--output-dir', str(tmp_path / 'one'), '--no-plot']) == 0
    # the command in a process of its own forks its workers (main() here spawns them)
    subprocess.run([str(Path(sys.executable).parent / 'sweep'), *args, '--jobs', '2',
                    '--output-dir', str(tmp_path / 'forked'), '--no-plot'],
                   check=True, capture_output=True, timeout=300)
    rows = read_rows(tmp_path / 'two')
    for other in ('one', 'forked'):
        assert (tmp_path / 'two' / 'sweep.csv').read_bytes() == \
            (tmp_path / other / 'sweep.csv').read_bytes()
    assert [(row['controller.gamma_y'], row['measurement_delay']) for row in rows] == [
        ('1.0', '0'), ('1.0', '10'), ('1.0', '60'), ('2.0', '0'), ('2.0', '10'), ('2.0', '60')]
    for row in rows:
        expected = summarize_columns(simulate(Scenario(
            rate_hz=100.0, duration=3.0, law=AdaptiveLawConfig(gamma_y=float(
                row['controller.gamma_y'])),
            plant=PlantConfig(measurement_delay=int(row['measurement_delay'])))), 1.0)
        assert number(row['rms_tracking_error']) == expected['rms_tracking_error']
        assert number(row['final_gain_y']) == expected['final_gain_y']
        assert number(row['final_gain_r']) == expected['final_gain_r']
        assert row['bounded'] == ('0' if expected['diverged'] else '1')
    assert (tmp_path / 'two' / 'sweep.png').stat().st_size > 10000
    assert not (tmp_path / 'one' / 'sweep.png').exists()
    summary = json.loads((tmp_path / 'two' / 'sweep.json').read_text())
    assert summary['runs'] == 6 and summary['swept'] == ['controller.gamma_y',
                                                         'measurement_delay']


def test_a_row_equals_run_scenario_on_the_nodes_with_the_same_files(tmp_path):
    lesson = REPO / 'config' / 'lesson_study.yaml'
    lossy = tmp_path / 'lossy.yaml'
    lossy.write_text('plant:\n  ros__parameters:\n    measurement_dropout: 0.2\n'
                     '    measurement_delay: 3\n')
    assert main(['--params-file', str(lesson), '--vary', 'plant.measurement_dropout=0.2',
                 '--vary', 'plant.measurement_delay=3', '--duration', '2', '--rms-from', '1',
                 '--quiet', '--no-plot', '--output-dir', str(tmp_path / 'sweep')]) == 0
    (row,) = read_rows(tmp_path / 'sweep')
    assert run_scenario.main(['--params-file', str(lesson), '--params-file', str(lossy),
                              '--duration', '2', '--rms-from', '1', '--quiet', '--no-plot',
                              '--output-dir', str(tmp_path / 'nodes')]) == 0
    nodes = json.loads((tmp_path / 'nodes' / 'summary.json').read_text())
    assert number(row['rms_tracking_error']) == nodes['rms_tracking_error']
    assert number(row['final_gain_y']) == nodes['final_gain_y']
    assert number(row['final_gain_r']) == nodes['final_gain_r']
    assert int(row['lost_measurements']) == nodes['lost_measurements'] > 100


@pytest.mark.parametrize('scenario', [
    Scenario(duration=4.0, rate_hz=200.0, plant=PlantConfig(measurement_dropout=0.3)),
    Scenario(duration=6.0, rate_hz=100.0, law=AdaptiveLawConfig(gamma_y=80.0, gamma_r=80.0),
             plant=PlantConfig(measurement_delay=40, measurement_dropout=0.1)),
], ids=['lossy', 'diverging'])
def test_the_summary_of_columns_is_the_summary_of_the_streamed_rows(tmp_path, scenario):
    with np.errstate(all='ignore'):  # the diverging run overflows, as it should
        columns = simulate(scenario)
    stream = ResultsStream(tmp_path / 'results.csv', 1.0)
    for row in zip(*(columns[name].tolist() for name in COLUMNS)):
        stream.add(row)  # floats, as the nodes' samples arrive
    stream.finish()
    expected = stream.summary()
    assert summarize_columns(columns, 1.0) == expected
    assert expected['lost_measurements'] > 0
    if scenario.law.gamma_y > 10:
        assert expected['diverged'] and expected['rms_tracking_error'] is None


def test_a_random_sample_is_reproducible_and_stays_in_its_ranges(tmp_path):
    args = ['--vary', 'measurement_delay=0:30', '--vary', 'reference_generator.amplitude=0.1:1',
            '--random', '12', '--seed', '7', '--duration', '1', '--rate', '100', '--quiet',
            '--rms-from', '0']
    for name in ('a', 'b'):
        assert main(args + ['--output-dir', str(tmp_path / name)]) == 0
    assert (tmp_path / 'a' / 'sweep.csv').read_bytes() == \
        (tmp_path / 'b' / 'sweep.csv').read_bytes()
    rows = read_rows(tmp_path / 'a')
    assert len(rows) == 12
    delays = [row['measurement_delay'] for row in rows]
    assert all(text.isdigit() and 0 <= int(text) <= 30 for text in delays)
    assert len(set(delays)) > 3
    assert all(0.1 <= float(row['reference_generator.amplitude']) <= 1.0 for row in rows)
    assert (tmp_path / 'a' / 'sweep.png').is_file()  # a scatter of the two


def test_text_parameters_sweep_by_list_and_a_list_entry_by_index(tmp_path):
    assert main(['--vary', 'leakage=none,sigma', '--vary', 'leakage_gain=0.5',
                 '--vary', 'plant.schedule_b[1]=0.8,-0.8', '--duration', '2', '--rate', '100',
                 '--quiet', '--rms-from', '0', '--output-dir', str(tmp_path)]) == 0
    rows = read_rows(tmp_path)
    assert [(row['leakage'], row['plant.schedule_b[1]']) for row in rows] == [
        ('none', '0.8'), ('none', '-0.8'), ('sigma', '0.8'), ('sigma', '-0.8')]
    expected = summarize_columns(simulate(Scenario(
        rate_hz=100.0, duration=2.0, law=AdaptiveLawConfig(leakage='sigma', leakage_gain=0.5),
        plant=PlantConfig(schedule_b=(1.2, -0.8)))), 0.0)
    assert number(rows[3]['final_gain_y']) == expected['final_gain_y']
    assert not (tmp_path / 'sweep.png').exists()  # no figure over a text parameter


@pytest.mark.parametrize('vary, message', [
    (['gama_y=1,2'], "no node has a parameter 'gama_y'"),
    (['initial_output=0,1'], 'reference_model and plant both have'),
    (['plant.gamma_y=1'], "node 'plant' has no parameter 'gamma_y'"),
    (['schedule_a=1'], 'is a list; sweep one entry'),
    (['plant.schedule_a[5]=-1'], 'there is no entry 5'),
    (['gamma_y[0]=1'], 'is not a list'),
    (['measurement_delay=0:1:3'], '0.5 is not a whole number'),
    (['gamma_y=0,1'], "'gamma_y' = 0.0 is invalid: must be > 0"),
    (['gamma_y=1:2'], 'start:stop:count or a,b,c'),
    (['gamma_y'], 'write NAME=VALUES'),
    (['gamma_y=1,x'], "'x' is not a number"),
    (['gamma_y=1', 'controller.gamma_y=2'], 'is given twice'),
    (['rate_hz=0,100'], "'rate_hz' = 0.0 is invalid"),
    (['freeze_on_low_excitation=maybe'], "'maybe' is not true or false"),
])
def test_a_bad_sweep_is_refused_before_any_run_naming_the_rule(tmp_path, capsys, vary, message):
    args = [part for text in vary for part in ('--vary', text)]
    assert main(args + ['--duration', '1', '--output-dir', str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert error.startswith('sweep: error:') and message in error, error
    assert not (tmp_path / 'sweep.csv').exists()


@pytest.mark.parametrize('section, name, node', [
    ('controller', 'gama_y', "node 'controller' has no"),  # a misspelt gamma_y: ran the default
    ('/**', 'bogus', 'no node has the /**'),
])
def test_a_parameter_no_node_has_is_refused_as_run_scenario_refuses_it(
        tmp_path, capsys, section, name, node):
    params = tmp_path / 'p.yaml'
    params.write_text(f'{section}:\n  ros__parameters:\n    {name}: 50.0\n')
    assert main(['--params-file', str(params), '--vary', 'gamma_r=1,2', '--duration', '1',
                 '--output-dir', str(tmp_path / 'out')]) == 2
    assert capsys.readouterr().err == f"sweep: error: {node} parameters ['{name}']\n"
    assert not (tmp_path / 'out' / 'sweep.csv').exists()
    if section == '/**':
        return
    # what the nodes declare beyond the loop's parameters is named, not refused
    params.write_text('controller:\n  ros__parameters:\n    diagnostics_period: 2.0\n'
                      '    qos_overrides./control.publisher.depth: 5\n')
    assert main(['--params-file', str(params), '--vary', 'gamma_r=1', '--duration', '1',
                 '--rms-from', '0', '--jobs', '1', '--output-dir', str(tmp_path / 'out'),
                 '--no-plot', '--quiet']) == 0
    assert 'diagnostics_period, qos_overrides./control.publisher.depth matter only on the ' \
        'nodes' in capsys.readouterr().err


@pytest.mark.parametrize('law, vary, owner', [
    ('direct_str', 'controller.gamma_r=1,2', 'mrac'),
    ('direct_str', 'initial_gain_y=0,0.5', 'mrac'),
    ('mrac', 'forgetting=0.98,1', 'direct_str'),
])
def test_a_parameter_the_law_does_not_use_is_refused_as_sweeping_nothing(
        tmp_path, capsys, law, vary, owner):
    # every run was the same run: the law in force ignores the swept parameter
    params = tmp_path / 'p.yaml'
    params.write_text(f'controller:\n  ros__parameters:\n    law: {law}\n')
    assert main(['--params-file', str(params), '--vary', vary, '--duration', '1',
                 '--output-dir', str(tmp_path / 'out')]) == 2
    label = vary.split('=')[0]
    assert capsys.readouterr().err == (
        f'sweep: error: --vary {label}: law {law} does not use it (a parameter of law '
        f'{owner}): every run would be the same; set controller.law\n')
    assert not (tmp_path / 'out' / 'sweep.csv').exists()
    # with both laws swept, each run uses it or not: it is swept
    assert main(['--vary', 'controller.law=mrac,direct_str', '--vary', vary, '--duration',
                 '0.1', '--rms-from', '0', '--jobs', '1', '--quiet', '--no-plot',
                 '--output-dir', str(tmp_path / 'both')]) == 0


def test_a_figure_of_an_earlier_sweep_is_not_left_beside_new_results(tmp_path, capsys):
    # a sweep that draws no figure (--no-plot, or one value of one parameter) left the last
    # sweep's sweep.png next to its own CSV, as if it were of these runs
    common = ['--duration', '1', '--rms-from', '0', '--jobs', '1', '--quiet',
              '--output-dir', str(tmp_path)]
    assert main(['--vary', 'gamma_r=1,2'] + common) == 0
    assert (tmp_path / 'sweep.png').is_file()
    for extra in (['--no-plot'], []):
        if extra:
            assert main(['--vary', 'gamma_r=1,3'] + extra + common) == 0
        else:  # a single value draws nothing
            assert main(['--vary', 'gamma_r=1,2'] + common) == 0
            assert main(['--vary', 'gamma_r=1'] + common) == 0
        assert not (tmp_path / 'sweep.png').exists()
        assert f'sweep: removed {tmp_path / "sweep.png"} of an earlier sweep' in \
            capsys.readouterr().err


def test_node_only_parameters_of_the_files_are_named_and_progress_is_shown(tmp_path, capsys):
    assert main(['--params-file', str(REPO / 'config' / 'lesson_study.yaml'),
                 '--vary', 'gamma_r=1,2,3', '--duration', '1', '--jobs', '1', '--rms-from', '0',
                 '--output-dir', str(tmp_path), '--no-plot']) == 0
    captured = capsys.readouterr()
    assert 'sweep: controller: input_timeout matter only on the nodes' in captured.err
    progress = [line for line in captured.err.splitlines() if 'runs,' in line]
    assert progress and progress[-1].startswith('[' + '#' * 30 + '] 3/3 runs')
    assert '3 of 3 runs bounded' in captured.out
    assert math.isfinite(float(read_rows(tmp_path)[0]['rms_tracking_error']))


@pytest.mark.parametrize('vary, rms_from, found', [
    (['controller.gamma_r=0.5,8,2'], 1.0, None),
    (['controller.gamma_r=1,2'], 5.0, 'no RMS: no bounded run has a sample at t >= 5 s (runs '
     'of 2 s)'),
    (['controller.gamma_r=1e4,1e6', 'controller.gamma_y=1e6'], 1.0,
     'no RMS: no run stayed bounded'),
])
def test_the_best_run_is_the_bounded_one_of_smallest_rms_or_none_said_why(
        tmp_path, capsys, vary, rms_from, found):
    args = [item for axis in vary for item in ('--vary', axis)]
    assert main(args + ['--duration', '2', '--rms-from', str(rms_from), '--jobs', '1',
                        '--quiet', '--no-plot', '--output-dir', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    rows = read_rows(tmp_path)
    best = json.loads((tmp_path / 'sweep.json').read_text())['best']
    ranked = sorted((number(row['rms_tracking_error']), int(row['run'])) for row in rows
                    if row['bounded'] == '1' and row['rms_tracking_error'] != '')
    if found is None:  # from the CSV, not from the summary's own choice
        rms, run = ranked[0]
        assert (best['run'], best['rms_tracking_error']) == (run, rms)
        assert f'smallest RMS {rms!r} at run {run} (controller.gamma_r=' in out
    else:
        assert ranked == [] and best is None
        assert f'; {found}; ' in out and 'None' not in out, out


@pytest.mark.slow
def test_the_readme_sweeps_run_as_written(tmp_path):
    text = (REPO / 'README.md').read_text()
    section = text[text.index('## Sweeps: many runs offline'):]
    block = re.search(r'```bash\n(.*?)```', section, re.S).group(1)
    commands = [shlex.split(command) for command in block.replace('\\\n', ' ').splitlines()]
    expected_runs = {'/tmp/gains': 400, '/tmp/monte_carlo': 1000, '/tmp/random': 1000}
    assert len(commands) == len(expected_runs)
    for words in commands:
        assert words[0] == '.venv/bin/sweep'
        directory = words[words.index('--output-dir') + 1]
        out = tmp_path / Path(directory).name  # the one change: a directory of the test's
        words = [str(Path(sys.executable).parent / 'sweep'),
                 *[str(out) if word == directory else word for word in words[1:]]]
        result = subprocess.run(words, cwd=REPO, capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stderr
        rows = read_rows(out)
        assert len(rows) == expected_runs[directory]
        assert (out / 'sweep.png').is_file() and (out / 'sweep.json').is_file()


def test_ctrl_c_stops_every_worker_and_writes_nothing(tmp_path):
    import os
    import signal
    from direct_str_ros.tools.processes import read_until
    command = [str(Path(sys.executable).parent / 'sweep'), '--vary', 'gamma_y=0.5:5:100',
               '--vary', 'gamma_r=0.5:5:100', '--jobs', '2', '--output-dir', str(tmp_path)]
    # its own process group, as a terminal's foreground job: Ctrl-C reaches every worker
    process = subprocess.Popen(command, start_new_session=True, text=True,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        read_until(process.stdout, lambda line: ' runs, ' in line, timeout=120.0)
        os.killpg(process.pid, signal.SIGINT)
        assert process.wait(timeout=60) == 130
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert 'sweep: interrupted; no results written' in process.stdout.read()
    assert not list(tmp_path.iterdir())


def test_runs_share_the_parts_no_axis_changes_and_each_is_still_checked():
    built = {}
    table = {'plant': {'schedule_a': [1.0, 2.0], 'schedule_times': [0.0, 10.0]},
             'controller': {'gamma_y': 2.0}}
    first, _ = scenario_from_parameters(table, 3.0, 100.0, built)
    again, _ = scenario_from_parameters({**table, 'controller': {'gamma_y': 3.0}}, 3.0, 100.0,
                                        built)
    fresh, _ = scenario_from_parameters(table, 3.0, 100.0)
    assert first == fresh and again.law.gamma_y == 3.0 and first.law.gamma_y == 2.0
    assert again.plant is first.plant  # made once for both runs
    assert again.law is not first.law
    # 2 == 2.0 with the same hash, but a configuration may tell them apart: not shared
    whole, _ = scenario_from_parameters({**table, 'controller': {'gamma_y': 2}}, 3.0, 100.0,
                                        built)
    assert whole.plant is first.plant and whole.law is not first.law
    bad = {**table, 'controller': {'gamma_y': -1.0}}
    for _ in range(2):  # a refused part is never kept: refused again
        with pytest.raises(ParameterError, match='gamma_y'):
            scenario_from_parameters(bad, 3.0, 100.0, built)


def test_workers_start_only_by_a_known_method():
    with pytest.raises(ValueError, match="start_method 'forkserver' is not one of"):
        run_all([Scenario(duration=0.01)], 0.0, 2, start_method='forkserver')


def test_only_the_command_forks_its_workers(tmp_path, monkeypatch):
    import direct_str_ros.tools.sweep as sweep
    asked = []

    def recorded(scenarios, rms_from, jobs, progress=None, start_method='spawn'):
        asked.append(start_method)
        return [(0.1, 1.0, 1.0, True, None, 0)] * len(scenarios)
    monkeypatch.setattr(sweep, 'run_all', recorded)
    args = ['sweep', '--vary', 'gamma_r=1,2', '--duration', '1', '--quiet', '--no-plot']
    monkeypatch.setattr(sys, 'argv', args + ['--output-dir', str(tmp_path / 'command')])
    assert sweep.command() == 0
    assert sweep.main(args[1:] + ['--output-dir', str(tmp_path / 'main')]) == 0
    assert asked == ['fork', 'spawn']  # the command's own process, then a library call
