"""The standalone lockstep clock writes a self-tuner's run with its estimate's columns."""

from pathlib import Path

from direct_str_ros.tools.processes import start_node, stop
from direct_str_ros.tools.scenario import main, NODES
from test_results_faults import wait_for

CONFIG = str(Path(__file__).resolve().parents[1] / 'config' / 'astrom_wittenmark_3_7.yaml')
LOCKSTEP = ('--params-file', CONFIG, '-p', 'use_sim_time:=true', '-p', 'lockstep:=true')


def test_a_self_tuners_run_of_processes_equals_run_scenarios_byte_for_byte(
        processes, tmp_path):
    # the recipe of README's four processes, with the self-tuner's file and its columns
    processes += [start_node(name, *LOCKSTEP) for name in NODES]
    results = tmp_path / 'lockstep_results.csv'
    # (the file's section for the clock outranks a plain -p: this one names the node)
    clock = start_node('lockstep_clock', '--params-file', CONFIG,
                       '-p', 'lockstep_clock:duration:=30.0',
                       '-p', f'results_file:={results}', '-p', 'results_law:=direct_str')
    processes.append(clock)
    code, output = wait_for(clock, timeout=120.0)
    assert code == 0, output
    out = tmp_path / 'out'
    assert main(['--params-file', CONFIG, '--duration', '30', '--output-dir', str(out),
                 '--quiet', '--no-plot']) == 0
    expected = (out / 'results.csv').read_bytes()
    assert expected.splitlines()[0] == (b'time,reference,plant_output,model_output,'
                                        b'tracking_error,control,r0,r1,s0,s1,t0')
    assert results.read_bytes() == expected
    assert stop(processes[:4]) == [0, 0, 0, 0]


def test_an_unknown_results_law_is_refused_with_the_rule(tmp_path):
    clock = start_node('lockstep_clock', '-p', f'results_file:={tmp_path / "r.csv"}',
                       '-p', 'results_law:=pid')
    code, output = wait_for(clock, timeout=60.0)
    assert code != 0
    assert 'results_law' in output and "'pid'" in output and 'mrac' in output, output
    assert not list(tmp_path.iterdir())


def test_a_refused_clock_leaves_no_results_file_behind(ros, tmp_path):
    import pytest
    from direct_str_ros.core.validation import ParameterError
    from direct_str_ros.nodes.lockstep_clock_node import LockstepClock
    from rclpy.parameter import Parameter
    results = tmp_path / 'r.csv'
    with pytest.raises(ParameterError, match='timing_log'):
        LockstepClock(context=ros.context, parameter_overrides=[
            Parameter('results_file', value=str(results)),
            Parameter('timing_log', value=str(tmp_path / 'missing' / 't.npz'))])
    assert not list(tmp_path.iterdir())  # neither the file nor its .partial
