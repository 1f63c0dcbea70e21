"""
Results that an outsider, a full disk or a strange command line could lose or falsify.

Issue 13, faults 4 and 7 and two smaller ones: an outsider's ``/clock`` stops a lockstep run
at once with the intruder named and keeps the rows computed so far, marked as partial; a
full disk (a real 16 KiB tmpfs) ends a run with one line and an exit code of its own; the
NaNs of a diverged run are not lost measurements; a ``-p`` value that is not in force is
said so. Real nodes and real DDS on the loopback, every wait bounded by an explicit condition.
"""

import csv
import json
import math
import os
from pathlib import Path
import subprocess
import sys
import time

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.nodes.lockstep_clock_node import LockstepClock
from direct_str_ros.nodes.qos import WALL_SUBSCRIPTION_QOS
from direct_str_ros.offline.sampled_loop import COLUMNS, Scenario, simulate
from direct_str_ros.tools.processes import read_until, start_node, stop
from direct_str_ros.tools.results import ResultsStream, summarize_columns, write_csv
from direct_str_ros.tools.scenario import main, NODES
from direct_str_ros.tools.sweep import main as sweep_main
from helpers import spin_until, tmpfs
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

#: run_scenario's and lockstep_clock's exit code when a result cannot be written.
WRITE_FAILED = 3
LOCKSTEP = ('-p', 'use_sim_time:=true', '-p', 'lockstep:=true', '-p', 'rate_hz:=100.0')
#: The times the outsider publishes, seconds (the review's reproduction).
INTRUDER_TIMES = (1000.0, 0.5, 3.0)


class Outsider:
    """A node of the test in the run's domain: counts samples of 'reference', owns /clock."""

    def __init__(self, ros):
        self.node = ros.node(Node('clock_intruder', context=ros.context))
        self.references = []
        self.node.create_subscription(Float64, 'reference',
                                      lambda message: self.references.append(message.data),
                                      WALL_SUBSCRIPTION_QOS)
        self.clock = self.node.create_publisher(Clock, '/clock', 10)
        self.executor = ros.executor(self.node)

    def intrude(self, subscribers: int, run: subprocess.Popen) -> None:
        """
        Wait until the run is under way and ``subscribers`` listen on /clock, then publish.

        The times go out again every 0.1 s until ``run`` has exited (60 s at most): this
        writer has matched the run's readers, but a reader may not have matched this writer
        yet (discovery is asynchronous), and a volatile sample sent before that is lost.

        :param subscribers: the /clock subscriptions of the run (its nodes and its clock; in
            run_scenario's one process, its clock's alone)
        :param run: the process that must stop
        """
        spin_until(self.executor, lambda: len(self.references) >= 30, timeout=90.0,
                   what='the run to be under way')
        spin_until(self.executor, lambda: self.clock.get_subscription_count() >= subscribers,
                   timeout=30.0, what=f'{subscribers} subscriptions on /clock')
        deadline = time.monotonic() + 60.0
        while run.poll() is None and time.monotonic() < deadline:
            for seconds in INTRUDER_TIMES:
                message = Clock()
                message.clock.sec, message.clock.nanosec = divmod(int(seconds * 1e9), 10**9)
                self.clock.publish(message)
            self.executor.spin_once(timeout_sec=0.1)


def wait_for(process: subprocess.Popen, timeout: float) -> tuple[int, str]:
    """Return a process's exit code and its whole output, killing it after ``timeout`` s."""
    try:
        output, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
        raise AssertionError(f'the process did not exit within {timeout:g} s: {output}')
    return process.returncode, output


def assert_undisturbed_prefix(partial: Path, tmp_path: Path, rows_at_least: int) -> None:
    """Check that a partial CSV is the first rows of the undisturbed run, byte for byte."""
    lines = partial.read_text().splitlines()
    assert lines[0] == ','.join(COLUMNS)
    assert len(lines) - 1 >= rows_at_least, len(lines)
    expected = tmp_path / 'expected.csv'
    write_csv(expected, simulate(Scenario(rate_hz=100.0, duration=(len(lines) - 1) / 100.0)))
    assert lines == expected.read_text().splitlines()


# -- 4. An outsider's /clock ---------------------------------------------------------------

def test_an_outsiders_clock_stops_a_lockstep_run_of_processes_at_once_and_keeps_its_rows(
        ros, processes, tmp_path):
    processes += [start_node(name, *LOCKSTEP) for name in NODES]
    results = tmp_path / 'lockstep_results.csv'
    clock = start_node('lockstep_clock', '-p', 'rate_hz:=100.0', '-p', 'duration:=1000.0',
                       '-p', f'results_file:={results}', '-p', 'stall_timeout:=20.0')
    processes.append(clock)
    Outsider(ros).intrude(subscribers=5, run=clock)
    code, output = wait_for(clock, timeout=60.0)
    assert code == 1, output
    assert 'lockstep run stopped' in output and '/clock' in output, output
    assert '/clock_intruder' in output, output
    assert 'stalled' not in output, output  # stopped at once, not after stall_timeout
    partial = results.with_name(results.name + '.partial')
    assert f'kept the rows computed so far in {partial}' in output, output
    assert not results.exists()
    assert_undisturbed_prefix(partial, tmp_path, rows_at_least=20)
    assert stop(processes[:4]) == [0, 0, 0, 0]


def test_an_outsiders_clock_in_its_domain_stops_run_scenario_at_once_and_keeps_its_rows(
        ros, processes, tmp_path):
    out = tmp_path / 'out'
    run = subprocess.Popen(
        [sys.executable, '-m', 'direct_str_ros.tools.scenario', '--duration', '1000',
         '--rate', '100', '--output-dir', str(out), '--quiet', '--no-plot', '--stall-timeout',
         '20', '--domain-id', os.environ['ROS_DOMAIN_ID']],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    processes.append(run)
    # (only the clock listens on /clock: run_scenario gives its nodes their time by calls)
    Outsider(ros).intrude(subscribers=1, run=run)
    code, output = wait_for(run, timeout=60.0)
    assert code == 1, output
    error = [line for line in output.splitlines() if line.startswith('run_scenario: error:')]
    assert len(error) == 1, output
    assert '/clock' in error[0] and '/clock_intruder' in error[0], output
    partial = out / 'results.csv.partial'
    assert f'kept the rows computed so far in {partial}' in error[0], output
    assert 'Traceback' not in output and 'stalled' not in output, output
    assert not (out / 'results.csv').exists() and not (out / 'summary.json').exists()
    assert_undisturbed_prefix(partial, tmp_path, rows_at_least=20)


def test_an_intruder_the_graph_cannot_name_yet_is_waited_for_then_named(ros):
    # DDS may announce the intruder's publisher before its node's name: rmw then calls it
    # _NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_, which must not be taken for a name
    clock = ros.node(LockstepClock(context=ros.context, parameter_overrides=[
        Parameter('rate_hz', value=100.0), Parameter('duration', value=100.0)]))
    graph = ['_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_']
    clock.clock_publishers = lambda: list(graph)
    foreign = Clock()
    foreign.clock.sec = 1000
    clock._watch_clock(foreign)
    assert clock.failure is None  # still waiting for the name (within NAMING_GRACE)
    graph[:] = ['/clock_intruder']
    clock._stop_intrusion()  # what the retry timer calls next
    assert clock.failure is not None and '/clock_intruder' in clock.failure
    assert '_NODE_NAME_UNKNOWN_' not in clock.failure


def test_a_second_source_the_graph_cannot_name_yet_holds_the_run_then_is_named(ros):
    # the clock stopped at once naming both publishers _NODE_NAMESPACE_UNKNOWN_/... (found
    # from outside): it now holds the run (no tick advances) until discovery names them
    clock = ros.node(LockstepClock(context=ros.context, parameter_overrides=[
        Parameter('rate_hz', value=100.0), Parameter('duration', value=100.0)]))
    unknown = '_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_'
    graph = {'plant_output': ['/plant', unknown]}
    clock.publishers_of = lambda topic: list(graph.get(topic, [f'/{topic}_node']))
    clock.clock_publishers = lambda: []
    clock._retry()
    assert clock.failure is None and not clock.done  # held, within NAMING_GRACE
    tick = clock.tick
    clock._receiver('reference')(Float64(data=1.0))  # samples come: nothing advances
    assert clock.tick == tick
    graph['plant_output'] = ['/intruder', '/plant']
    clock._retry()
    assert clock.failure is not None and clock.done
    assert "2 publishers on sync topic 'plant_output' (/intruder, /plant)" in clock.failure
    assert 'UNKNOWN' not in clock.failure


def test_a_clock_publisher_that_publishes_nothing_does_not_stop_the_run(ros, tmp_path):
    # Only what arrives on /clock can disturb the nodes: a publisher that exists but never
    # publishes (a test driver, a tool that may publish later) is logged, not fatal.
    silent = ros.node(Node('silent_clock', context=ros.context))
    silent.create_publisher(Clock, '/clock', 10)
    out = tmp_path / 'out'
    assert main(['--duration', '1', '--rate', '100', '--output-dir', str(out), '--quiet',
                 '--no-plot', '--domain-id', os.environ['ROS_DOMAIN_ID']]) == 0
    assert (out / 'results.csv').exists()


# -- 7. A full disk --------------------------------------------------------------------------

@pytest.fixture
def tiny_disk(tmp_path):
    """Yield a directory on a real 16 KiB tmpfs, unmounted afterwards."""
    with tmpfs(tmp_path / 'disk', 'size=16k') as path:
        yield path


def run_scenario(*args: str) -> subprocess.CompletedProcess:
    """Run ``run_scenario`` in a process of its own, as a user starts it."""
    return subprocess.run([sys.executable, '-m', 'direct_str_ros.tools.scenario', *args],
                          capture_output=True, text=True, timeout=300)


def test_run_scenario_on_a_full_disk_says_so_in_one_line_and_leaves_nothing(tiny_disk):
    result = run_scenario('--duration', '10', '--rate', '100', '--output-dir', str(tiny_disk),
                          '--quiet')
    assert result.returncode == WRITE_FAILED, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if 'run_scenario: error:' in line]
    assert len(errors) == 1, result.stderr
    assert f"{tiny_disk / 'results.csv.partial'}" in errors[0], errors
    assert 'No space left on device' in errors[0] and 'removed it' in errors[0], errors
    assert list(tiny_disk.iterdir()) == []  # the partial file does not keep the disk full


def test_run_scenario_keeps_a_complete_csv_when_only_the_figure_does_not_fit(tiny_disk):
    result = run_scenario('--duration', '0.5', '--rate', '100', '--output-dir',
                          str(tiny_disk), '--quiet')
    assert result.returncode == WRITE_FAILED, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    errors = [line for line in result.stderr.splitlines() if 'run_scenario: error:' in line]
    assert len(errors) == 1 and f"{tiny_disk / 'results.png'}" in errors[0], result.stderr
    assert 'No space left on device' in errors[0], errors
    assert sorted(path.name for path in tiny_disk.iterdir()) == ['results.csv',
                                                                 'summary.json']
    assert json.loads((tiny_disk / 'summary.json').read_text())['samples'] == 50
    assert len((tiny_disk / 'results.csv').read_text().splitlines()) == 51


def test_the_lockstep_clocks_results_file_on_a_full_disk_ends_the_run_in_one_line(
        processes, tiny_disk):
    processes += [start_node(name, *LOCKSTEP) for name in NODES]
    results = tiny_disk / 'lockstep_results.csv'
    clock = start_node('lockstep_clock', '-p', 'rate_hz:=100.0', '-p', 'duration:=100.0',
                       '-p', f'results_file:={results}')
    processes.append(clock)
    code, output = wait_for(clock, timeout=120.0)
    assert code == WRITE_FAILED, output
    assert 'Traceback' not in output, output
    errors = [line for line in output.splitlines() if 'No space left on device' in line]
    assert len(errors) == 1 and f'{results}.partial' in errors[0], output
    assert 'removed it' in errors[0], output
    assert list(tiny_disk.iterdir()) == []
    assert stop(processes[:4]) == [0, 0, 0, 0]


# -- lost measurements are only those the channel lost -------------------------------------

@pytest.mark.parametrize('values, ignored', [
    ([0.0, 1.0, -2.0], ()),
    ([0.0, 1e6, -1e6], ()),                       # the limit itself is not divergence
    ([0.0, 1e6, np.nextafter(-1e6, -np.inf)], ()),
    ([0.0, np.nan, 1.0], ()),
    ([0.0, np.nan, 1.0], (1,)),                   # a lost sample is left out
    ([np.nan, np.inf, 1.0], (0,)),
    ([1.0, -np.inf], ()),
    ([np.nan, np.nan], (0, 1)),
    ([], ()),
])
def test_the_first_divergence_is_the_first_value_the_rule_calls_diverged(values, ignored):
    # the oracle: the rule written out value by value (not finite, or beyond the limit)
    from direct_str_ros.core.divergence import DIVERGENCE_LIMIT, first_divergence
    array = np.array(values, dtype=float)
    ignore = np.array([k in ignored for k in range(len(values))], dtype=bool)
    expected = next((k for k, x in enumerate(values) if k not in ignored and
                     not (math.isfinite(x) and abs(x) <= DIVERGENCE_LIMIT)), None)
    assert first_divergence(array, ignore=ignore if ignored else None) == expected
    assert first_divergence(array, ignore=ignore) == expected


def test_the_nans_of_a_diverged_run_are_not_lost_measurements(tmp_path):
    with np.errstate(all='ignore'):  # it overflows, as it should
        columns = simulate(Scenario(rate_hz=100.0, duration=3.0, law=AdaptiveLawConfig(
            gamma_y=1.0e12, gamma_r=1.0e12)))
    assert np.isnan(columns['plant_output']).sum() > 100  # after the divergence
    stream = ResultsStream(tmp_path / 'results.csv', 1.0)
    for row in zip(*(columns[name].tolist() for name in COLUMNS)):
        stream.add(row)
    stream.finish()
    summary = stream.summary()
    assert summary['diverged'] and summary['lost_measurements'] == 0
    assert summarize_columns(columns, 1.0) == summary


def test_a_lost_measurement_before_the_divergence_is_still_counted(tmp_path):
    nan = float('nan')
    rows = [(0.01, 1.0, 0.1, 0.1, 0.0, 0.0, 0.0, 0.0),
            (0.02, 1.0, nan, 0.2, nan, 0.0, 0.0, 0.0),  # lost by the channel
            (0.03, 1.0, 0.3, 0.3, 0.0, 2.0e6, 0.0, 0.0),  # the control diverges
            (0.04, 1.0, nan, 0.4, nan, nan, nan, nan),  # the divergence, not a loss
            (0.05, 1.0, nan, 0.5, nan, nan, nan, nan)]
    stream = ResultsStream(tmp_path / 'results.csv', 0.0)
    for row in rows:
        stream.add(row)
    stream.discard()
    summary = stream.summary()
    assert summary['diverged_at'] == 0.03 and summary['lost_measurements'] == 1
    columns = {name: np.array([row[index] for row in rows])
               for index, name in enumerate(COLUMNS)}
    assert summarize_columns(columns, 0.0) == summary


def test_sweep_counts_no_lost_measurements_in_a_diverged_run(tmp_path):
    out = tmp_path / 'out'
    with np.errstate(all='ignore'):
        assert sweep_main(['--vary', 'gamma_y=1.0e12,1.5', '--vary', 'gamma_r=1.0e12,1.5',
                           '--duration', '3', '--rate', '100', '--rms-from', '0', '--jobs',
                           '1', '--quiet', '--no-plot', '--output-dir', str(out)]) == 0
    with open(out / 'sweep.csv', newline='') as file:
        rows = list(csv.DictReader(file))
    assert [row['bounded'] for row in rows] == ['0', '0', '0', '1']
    assert [row['lost_measurements'] for row in rows] == ['0', '0', '0', '0']


def test_run_scenario_counts_no_lost_measurements_in_a_diverged_run(tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('controller:\n  ros__parameters:\n    gamma_y: 1.0e12\n'
                      '    gamma_r: 1.0e12\n')
    out = tmp_path / 'out'
    assert main(['--params-file', str(params), '--duration', '2', '--rate', '100',
                 '--output-dir', str(out), '--quiet', '--no-plot']) == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['diverged'] is True and summary['lost_measurements'] == 0


# -- ROS arguments rcl cannot parse ------------------------------------------------------------

@pytest.mark.parametrize('node', ['plant', 'lockstep_clock'])
@pytest.mark.parametrize('arguments, problem', [
    (('--params-file', '{missing}'), "Couldn't parse params file: '--params-file {missing}'. "
                                     'Error: Error opening YAML file'),
    (('--params-file', '{bad}'), "Couldn't parse params file: '--params-file {bad}'. Error: "
                                 'Sequences can only be values and not keys in params. Error '
                                 'at line 1'),
    (('--bogus-flag',), "unknown ROS arguments ['--bogus-flag']"),
    (('-p', 'x'), "Couldn't parse parameter override rule: '-p x'"),
], ids=['missing file', 'bad yaml', 'unknown flag', 'bad -p'])
def test_a_node_program_refuses_ros_arguments_rcl_cannot_parse_in_one_line(
        tmp_path, node, arguments, problem):
    # rcl's parse errors came out of rclpy.init as a traceback and exit code 1
    names = {'missing': str(tmp_path / 'missing.yaml'), 'bad': str(tmp_path / 'bad.yaml')}
    (tmp_path / 'bad.yaml').write_text('a: [\n')
    started = start_node(node, *(word.format(**names) for word in arguments))
    code, output = wait_for(started, timeout=60.0)
    ours = [line for line in output.splitlines() if not line.startswith('[ERROR] [rcl]')]
    assert code == 2 and len(ours) == 1, output
    program, _, said = ours[0].partition(': error: ')
    assert program in (node, f'{node}_node.py') and said.startswith(problem.format(**names))
    assert 'Traceback' not in output and ', at /' not in ours[0]


# -- a -p value that is not in force -------------------------------------------------------

@pytest.mark.parametrize('node, name, in_file, given', [
    ('lockstep_clock', 'duration', '40.0', '8.0'),
    ('plant', 'rate_hz', '500.0', '250.0'),  # every node: the check is in the shared runner
])
def test_a_node_warns_when_a_params_file_overrides_a_command_line_value(
        processes, tmp_path, node, name, in_file, given):
    params = tmp_path / 'p.yaml'
    params.write_text(f'{node}:\n  ros__parameters:\n    {name}: {in_file}\n')
    # rcl applies its arguments in order: the file after -p overrides it
    started = start_node(node, '-p', f'{name}:={given}', '--params-file', str(params))
    processes.append(started)
    lines = read_until(started.stdout, lambda line: f'{name}:={given}' in line, timeout=60.0)
    assert 'WARN' in lines[-1] and f'{name} = {in_file} is in force' in lines[-1], lines
    assert f'give -p {node}:{name}:={given} after --params-file' in lines[-1], lines
    codes = stop([started])
    assert codes == [0], (codes, lines, started.stdout.read())  # what it said on the way out


def test_a_plain_p_after_a_file_with_the_node_s_section_and_a_wildcard_is_not_in_force(
        processes, tmp_path):
    # rclpy applies the overrides by node name in the order the names first appeared: the
    # file's /** comes first, a plain -p joins it, the node's own section comes after them
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    retry_period: 0.05\n'
                      'lockstep_clock:\n  ros__parameters:\n    duration: 40.0\n')
    plain = start_node('lockstep_clock', '--params-file', str(params), '-p', 'duration:=8.0')
    processes.append(plain)
    lines = read_until(plain.stdout, lambda line: 'duration:=8.0' in line, timeout=60.0)
    assert 'duration = 40.0 is in force' in lines[-1], lines
    assert stop([plain]) == [0]
    # what the warning says to give instead is in force: no warning, the run ends at 0.3 s
    advised = start_node('lockstep_clock', '--params-file', str(params), '-p',
                         'lockstep_clock:duration:=0.3', '-p', 'stall_timeout:=2.0')
    processes.append(advised)
    code, output = wait_for(advised, timeout=60.0)  # no nodes: it gives up after 2 s
    assert code == 1 and 'stalled' in output, output
    assert 'not in force' not in output, output


def test_in_a_namespace_the_warning_advises_the_file_since_no_p_can_name_the_node(
        processes, tmp_path):
    # rcl takes -p node:name:= for a node of that name in the root namespace only (it refuses
    # -p /loop_1/node:...): a namespaced node is told to use its section in a file
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    retry_period: 0.05\n'
                      '/loop_1/lockstep_clock:\n  ros__parameters:\n    duration: 40.0\n')
    section = "set duration in a --params-file's section for /loop_1/lockstep_clock"
    # one after the other: two lockstep clocks up together each see the other's /clock as an
    # intruder's, and stop their runs as failed (exit code 1) once they notice
    plain = start_node('lockstep_clock', '-r', '__ns:=/loop_1', '--params-file', str(params),
                       '-p', 'duration:=8.0')
    processes.append(plain)
    lines = read_until(plain.stdout, lambda line: 'duration:=8.0' in line, timeout=60.0)
    assert 'duration = 40.0 is in force, from a --params-file' in lines[-1], lines
    assert f'no -p can name a node in a namespace: {section}' in lines[-1], lines
    assert 'give -p' not in lines[-1], lines
    assert stop([plain]) == [0], plain.stdout.read()
    named = start_node('lockstep_clock', '-r', '__ns:=/loop_1', '-p',
                       'lockstep_clock:duration:=8.0')  # no file: the default stays
    processes.append(named)
    lines = read_until(named.stdout, lambda line: 'duration:=8.0' in line, timeout=60.0)
    assert 'WARN' in lines[-1] and '-p lockstep_clock:duration:=8.0 is not in force: rcl ' \
        'gives a -p that names its node to that node in the root namespace only, and this ' \
        'one is /loop_1/lockstep_clock; duration = 0.0 is in force' in lines[-1], lines
    assert section in lines[-1] and '--params-file (one after' not in lines[-1], lines
    assert stop([named]) == [0], named.stdout.read()


def test_the_lockstep_clock_says_nothing_when_the_command_line_value_is_in_force(
        processes, tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('lockstep_clock:\n  ros__parameters:\n    duration: 40.0\n')
    clock = start_node('lockstep_clock', '--params-file', str(params), '-p', 'duration:=0.3',
                       '-p', 'stall_timeout:=2.0')
    processes.append(clock)
    code, output = wait_for(clock, timeout=60.0)  # no nodes: it gives up after 2 s
    assert code == 1 and 'stalled' in output, output
    assert 'duration:=0.3' not in output, output


def test_run_scenario_warns_that_it_ignores_ros_arguments(tmp_path, capsys):
    params = tmp_path / 'p.yaml'
    params.write_text('lockstep_clock:\n  ros__parameters:\n    duration: 0.2\n')
    out = tmp_path / 'out'
    assert main(['--params-file', str(params), '--rate', '100', '--output-dir', str(out),
                 '--quiet', '--no-plot', '--ros-args', '-p', 'duration:=8.0']) == 0
    err = capsys.readouterr().err
    assert "run_scenario: warning: ignored ROS arguments ['-p', 'duration:=8.0']" in err
    assert json.loads((out / 'summary.json').read_text())['samples'] == 20


def test_ctrl_c_right_after_the_start_ends_every_start_cleanly(tmp_path):
    # rclpy's signal handlers shut the context down from a thread of their own; while the
    # EventsExecutor was taking the node's entities that made it abort (SIGABRT) about once in
    # 25 such starts under load. The handlers now go in once the executor holds them.
    params = tmp_path / 'p.yaml'
    params.write_text('lockstep_clock:\n  ros__parameters:\n    duration: 40.0\n')
    codes = []
    for _ in range(20):
        started = start_node('lockstep_clock', '-p', 'duration:=8.0', '--params-file',
                             str(params))
        try:
            read_until(started.stdout, lambda line: 'duration:=8.0' in line, timeout=60.0)
        finally:
            codes.append(stop([started])[0])
    assert codes == [0] * 20
