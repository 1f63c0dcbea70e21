"""Several loops side by side: namespaced sections of one file, one executor, one clock."""

from direct_str_ros.tools.results import read_csv, write_csv
from direct_str_ros.tools.scenario import main, run_loops, run_nodes
import numpy as np

FILE = """/**:
  ros__parameters:
    rate_hz: 200.0
/loop_1/plant:
  ros__parameters:
    schedule_times: [0.0]
    schedule_a: [-0.5]
    schedule_b: [2.0]
/loop_2/plant:
  ros__parameters:
    schedule_times: [0.0]
    schedule_a: [-2.0]
    schedule_b: [-1.0]
/loop_2/controller:
  ros__parameters:
    sign_b: -1
/**/reference_generator:
  ros__parameters:
    waveform: square
    angular_frequency: 2.0
lockstep_clock:
  ros__parameters:
    duration: 3.0
"""
PLANTS = {'/loop_1': {'schedule_times': [0.0], 'schedule_a': [-0.5], 'schedule_b': [2.0]},
          '/loop_2': {'schedule_times': [0.0], 'schedule_a': [-2.0], 'schedule_b': [-1.0]}}
REFERENCE = {'waveform': 'square', 'angular_frequency': 2.0}


def alone(namespace):
    table = {'plant': PLANTS[namespace], 'reference_generator': REFERENCE}
    if namespace == '/loop_2':
        table['controller'] = {'sign_b': -1}
    return run_nodes(table, duration=3.0, rate_hz=200.0).columns


def test_two_loops_in_one_executor_equal_each_loop_run_alone():
    loops = {namespace: {'plant': plant, 'reference_generator': REFERENCE}
             for namespace, plant in PLANTS.items()}
    loops['/loop_2']['controller'] = {'sign_b': -1}
    runs = run_loops(loops, duration=3.0, rate_hz=200.0)
    for namespace in PLANTS:
        single = alone(namespace)
        for name, values in runs[namespace].columns.items():
            assert np.array_equal(values, single[name]), (namespace, name)
    assert not np.array_equal(runs['/loop_1'].columns['plant_output'],
                              runs['/loop_2'].columns['plant_output'])


def test_run_scenario_runs_every_loop_a_file_describes(tmp_path, capsys):
    params = tmp_path / 'loops.yaml'
    params.write_text(FILE)
    out = tmp_path / 'out'
    assert main(['--params-file', str(params), '--output-dir', str(out), '--quiet',
                 '--no-plot']) == 0
    printed = capsys.readouterr().out
    assert '== loop /loop_1' in printed and '== loop /loop_2' in printed
    assert printed.count('RMS tracking error') == 2
    for namespace in PLANTS:
        expected = tmp_path / f'{namespace.strip("/")}.csv'
        write_csv(expected, alone(namespace))
        produced = out / namespace.strip('/') / 'results.csv'
        assert produced.read_bytes() == expected.read_bytes(), namespace
        assert read_csv(produced)['time'].size == 600


def test_a_root_section_beside_namespaced_loops_is_refused(tmp_path, capsys):
    params = tmp_path / 'loops.yaml'
    params.write_text(FILE + 'controller:\n  ros__parameters:\n    gamma_y: 2.0\n')
    assert main(['--params-file', str(params), '--output-dir', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert "sections ['controller'] are for nodes in the root namespace" in err
    assert 'write /**/<node> for all loops' in err
