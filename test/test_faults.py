"""
Fault injection: each fault an adversarial session found leaves a trace, none passes as OK.

One test (or a few) per reproduction of the "nothing silently wrong" issue, numbered as
there, on real nodes and real DDS on the loopback, every wait bounded by an explicit
condition.
"""

import json
import math
from pathlib import Path
import re
import shlex
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from direct_str_ros.core.discretization import zoh_step
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.lockstep_clock_node import LockstepClock
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.offline.sampled_loop import Scenario, simulate
from direct_str_ros.tools.processes import read_until, start_node, stop
from direct_str_ros.tools.results import PLOT_POINTS, ResultsStream, write_csv
from direct_str_ros.tools.scenario import main, NODES
from helpers import advance_clock, Driver, sim_params, spin_until, WAIT
import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Float64

REPO = Path(__file__).resolve().parents[1]
ERROR, WARN, OK = DiagnosticStatus.ERROR, DiagnosticStatus.WARN, DiagnosticStatus.OK


class Reports:
    """Every /diagnostics status received by a test node, by status name."""

    def __init__(self, node):
        self.statuses: list[DiagnosticStatus] = []
        node.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda msg: self.statuses.extend(msg.status), 50)

    def wait(self, executor, name, predicate, what, timeout=WAIT, step=None):
        """Spin (calling ``step`` between spins) until a status named ``name`` matches."""
        deadline = time.monotonic() + timeout

        def found():
            return next((s for s in self.statuses if s.name == name and predicate(s)), None)

        while found() is None:
            if time.monotonic() > deadline:
                seen = [(s.level, s.message) for s in self.statuses if s.name == name][-5:]
                raise AssertionError(f'no {name} status {what}; last seen: {seen}')
            if step is not None:
                step()
            executor.spin_once(timeout_sec=0.02)
        return found()


def values(status):
    return {pair.key: pair.value for pair in status.values}


def write(tmp_path, text, name='p.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


# -- 1. A diverging run is a result ---------------------------------------------------------

@pytest.mark.parametrize('controller', ['sign_b: -1', 'gamma_y: 1.0e12\n    gamma_r: 1.0e12'])
def test_1_a_diverging_run_completes_and_reports_the_divergence(tmp_path, capsys, controller):
    params = write(tmp_path, '/**:\n  ros__parameters:\n    rate_hz: 100.0\n'
                   f'controller:\n  ros__parameters:\n    {controller}\n')
    out = tmp_path / 'out'
    assert main(['--params-file', str(params), '--duration', '30', '--output-dir', str(out),
                 '--quiet']) == 0
    text = (out / 'summary.json').read_text()
    summary = json.loads(text)  # strict JSON: no Infinity or NaN in it
    assert 'Infinity' not in text and 'NaN' not in text
    assert summary['diverged'] is True
    assert 0.0 < summary['diverged_at'] <= 30.0
    assert summary['divergence'] and summary['divergence_limit'] == 1.0e6
    assert summary['samples'] == 3000
    assert (out / 'results.png').stat().st_size > 10000
    assert 'DIVERGED at t = ' in capsys.readouterr().out


def test_1_a_run_that_does_not_diverge_says_so(tmp_path):
    out = tmp_path / 'out'
    assert main(['--duration', '1', '--rate', '100', '--output-dir', str(out), '--quiet',
                 '--no-plot']) == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['diverged'] is False and summary['diverged_at'] is None


# -- 2. Absurd gains and control are not OK -------------------------------------------------

def controller_loop(ros, **parameters):
    values_ = {'rate_hz': 100.0, 'input_timeout': 1.0, 'diagnostics_period': 0.1,
               'excitation_threshold': 0.0}
    values_.update(parameters)
    controller = ros.node(ControllerNode(context=ros.context,
                                         parameter_overrides=sim_params(**values_)))
    driver = ros.node(Driver(ros.context, publish_to=('reference', 'plant_output',
                                                      'model_output')))
    reports = Reports(driver)
    executor = ros.executor(controller, driver)
    spin_until(executor, lambda: all(p.get_subscription_count() for p in driver.pubs.values()),
               what='the controller to subscribe')
    ticks = {'k': 0}

    def tick(r=1.0, y=0.5, y_m=0.4):
        received = controller.inputs[1].received
        driver.publish('reference', r)
        driver.publish('model_output', y_m)
        driver.publish('plant_output', y)
        spin_until(executor, lambda: controller.inputs[1].received > received, what='y')
        ticks['k'] += 1
        advance_clock(executor, driver, controller, ticks['k'] * 10_000_000)
    return controller, executor, reports, tick


def test_2_runaway_gains_report_divergence_not_ok(ros):
    controller, executor, reports, tick = controller_loop(ros, gamma_y=1.0e12, gamma_r=1.0e12)
    status = reports.wait(executor, 'controller: adaptive control',
                          lambda s: s.level == ERROR and 'diverging' in s.message,
                          'reporting divergence', step=tick)
    assert 'magnitude_limit' in status.message


def test_2_alternating_huge_samples_report_divergence_not_ok(ros):
    controller, executor, reports, tick = controller_loop(ros)
    sign = {'s': 1.0}

    def alternate():
        sign['s'] = -sign['s']
        tick(y=sign['s'] * 1e100, y_m=0.0)
    status = reports.wait(executor, 'controller: adaptive control',
                          lambda s: s.level == ERROR, 'at ERROR', step=alternate)
    assert 'diverging' in status.message or 'discarded' in status.message


# -- 3. Lockstep across processes is deterministic, started as README says -----------------

def readme_lockstep_recipe() -> list[str]:
    """Return the README's four-process lockstep block, one command per line."""
    text = (REPO / 'README.md').read_text()
    section = text[text.index('### Four processes in lockstep on simulated time'):]
    block = re.search(r'```bash\n(.*?)```', section, re.S).group(1)
    return [line for line in block.splitlines() if line.strip()]


def recipe_commands(params: Path) -> dict[str, list[str]]:
    """Return the recipe's commands, ``ros2 run direct_str_ros X`` as the installed file."""
    lines = readme_lockstep_recipe()
    assert lines[0] == 'P=config/lesson_study.yaml'
    commands = {}
    for line in lines[1:]:
        words = shlex.split(line.replace('$P', str(params)))
        assert words[:3] == ['ros2', 'run', 'direct_str_ros'], line
        commands[words[3]] = [str(Path(sys.executable).parent / words[3]), *words[4:]]
    assert sorted(commands) == sorted([*NODES, 'lockstep_clock'])
    return commands


@pytest.mark.slow
@pytest.mark.parametrize('order', [
    ('reference_generator', 'reference_model', 'plant', 'controller', 'lockstep_clock'),
    ('lockstep_clock', 'controller', 'plant', 'reference_model', 'reference_generator'),
    ('plant', 'lockstep_clock', 'reference_generator', 'controller', 'reference_model'),
])
def test_3_readme_recipe_in_any_order_is_bit_identical_to_run_scenario(
        tmp_path, processes, order):
    commands = recipe_commands(REPO / 'config' / 'lesson_study.yaml')
    started = {}
    for name in order:
        started[name] = subprocess.Popen(commands[name], cwd=tmp_path, text=True,
                                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        processes.append(started[name])
        time.sleep(0.5)  # a pause between terminals; the protocol must not depend on it
    clock = started['lockstep_clock']
    assert clock.wait(timeout=240) == 0, clock.stdout.read()
    expected = tmp_path / 'expected.csv'
    write_csv(expected, simulate(Scenario()))
    assert (tmp_path / 'lockstep_results.csv').read_bytes() == expected.read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize('clock_first', [False, True])
def test_3_the_loop_process_in_lockstep_is_bit_identical_to_run_scenario(
        tmp_path, processes, clock_first):
    text = (REPO / 'README.md').read_text()
    section = text[text.index('### Four processes in lockstep on simulated time'):]
    block = re.findall(r'```bash\n(.*?)```', section, re.S)[1]
    first, *lines = [line for line in block.splitlines() if line.strip()]
    assert first == 'P=config/lesson_study.yaml' and len(lines) == 2
    started = {}
    for line in reversed(lines) if clock_first else lines:
        words = shlex.split(line.replace('$P', str(REPO / 'config' / 'lesson_study.yaml')))
        assert words[:3] == ['ros2', 'run', 'direct_str_ros'], line
        started[words[3]] = subprocess.Popen(
            [str(Path(sys.executable).parent / words[3]), *words[4:]], cwd=tmp_path,
            text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        processes.append(started[words[3]])
        time.sleep(0.5)  # a pause between terminals; the protocol must not depend on it
    assert sorted(started) == ['lockstep_clock', 'loop']
    clock = started['lockstep_clock']
    assert clock.wait(timeout=240) == 0, clock.stdout.read()
    expected = tmp_path / 'expected.csv'
    write_csv(expected, simulate(Scenario()))
    assert (tmp_path / 'lockstep_results.csv').read_bytes() == expected.read_bytes()


# -- 4. A second publisher stops a lockstep run ---------------------------------------------

def test_4_a_second_publisher_on_a_sync_topic_stops_the_run(ros):
    nodes = [ros.node(NODES[name](context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, lockstep=True))) for name in NODES]
    clock = ros.node(LockstepClock(context=ros.context, parameter_overrides=[
        Parameter('rate_hz', value=100.0), Parameter('duration', value=100.0)]))
    executor = ros.executor(*nodes, clock)
    spin_until(executor, lambda: clock.tick > 20, what='the run to start')
    intruder = ros.node(Driver(ros.context, publish_to=('plant_output',)))
    executor.add_node(intruder)
    spin_until(executor, lambda: clock.failure is not None, what='the clock to stop the run')
    assert "publishers on sync topic 'plant_output'" in clock.failure
    assert '/plant' in clock.failure and '/test_driver' in clock.failure
    assert not clock.finished


# -- 5. A missing node is reported, and the run gives up ------------------------------------

def test_5_a_missing_node_is_named_and_the_clock_gives_up(ros, processes, tmp_path):
    lockstep = ('-p', 'use_sim_time:=true', '-p', 'lockstep:=true', '-p', 'rate_hz:=100.0')
    processes += [start_node(name, *lockstep) for name in ('reference_generator', 'plant',
                                                           'controller')]
    clock = start_node('lockstep_clock', '-p', 'rate_hz:=100.0', '-p', 'duration:=5.0',
                       '-p', 'stall_timeout:=4.0', '-p', 'report_period:=1.0')
    processes.append(clock)
    driver = ros.node(Driver(ros.context))
    reports = Reports(driver)
    # The nodes' reports are wall-clock timed: they come although simulated time stands still.
    status = reports.wait(ros.executor(driver), 'controller: tick rate',
                          lambda s: True, 'while simulated time stands still', timeout=60.0)
    assert status.level in (OK, WARN, ERROR)
    assert clock.wait(timeout=60) == 1
    output = clock.stdout.read()
    assert "'model_output' (no publisher: is its node running?)" in output
    assert 'waiting' in output and 'stalled' in output and 'stall_timeout' in output


# -- 6. Injection on wall-clock time is seen ------------------------------------------------

def test_6_a_second_fast_publisher_on_an_input_is_reported(ros):
    # On simulated time: four samples of the intruder and one of the plant per tick are
    # 500 Hz of node time against a 100 Hz node, however fast the machine runs the test.
    controller, executor, reports, tick = controller_loop(ros, diagnostics_period=0.2)
    intruder_node = ros.node(Driver(ros.context))
    intruder = intruder_node.create_publisher(Float64, 'plant_output', 10)
    executor.add_node(intruder_node)
    spin_until(executor, lambda: intruder.get_subscription_count() > 0, what='the intruder')

    def flood():
        target = controller.inputs[1].received + 4
        deadline = time.monotonic() + WAIT
        while controller.inputs[1].received < target:  # (a lost sample is sent again)
            assert time.monotonic() < deadline, 'the controller does not receive the intruder'
            intruder.publish(Float64(data=0.5))
            executor.spin_once(timeout_sec=0.01)
        tick()

    status = reports.wait(executor, 'controller: adaptive control',
                          lambda s: "2 publishers on 'plant_output'" in s.message and
                          'arrives at' in s.message, 'naming both faults', step=flood)
    assert status.level == WARN
    assert int(values(status)['plant_output.publishers']) == 2


def test_6_an_input_s_publishers_are_counted_on_its_remapped_topic(ros):
    # The report counts publishers on the topic the input really subscribes to: remapped,
    # /elsewhere/control has two; /control, the name before the remap, has one (not counted).
    plant = ros.node(PlantNode(context=ros.context, cli_args=[
        '--ros-args', '-r', 'control:=/elsewhere/control'],
        parameter_overrides=[Parameter('diagnostics_period', value=0.2)]))
    listener = ros.node(rclpy.create_node('report_listener', context=ros.context))
    reports = Reports(listener)
    for name, topic in (('remapped_a', '/elsewhere/control'),
                        ('remapped_b', '/elsewhere/control'), ('unremapped', '/control')):
        ros.node(rclpy.create_node(name, context=ros.context)).create_publisher(
            Float64, topic, 10)
    executor = ros.executor(plant, listener)
    status = reports.wait(executor, 'plant: plant simulation',
                          lambda s: values(s).get('control.publishers') == '2',
                          'counting the two publishers of /elsewhere/control')
    assert status.level == WARN
    assert "2 publishers on 'control' (/remapped_a, /remapped_b)" in status.message


# -- 7. run_scenario keeps to itself --------------------------------------------------------

def test_7_run_scenario_is_not_disturbed_by_nodes_running_in_the_domain(
        ros, processes, tmp_path):
    processes += [start_node(name) for name in NODES]  # the four nodes on wall-clock time
    driver = ros.node(Driver(ros.context, listen_to=('control',)))
    spin_until(ros.executor(driver), lambda: len(driver.received['control']) > 20,
               timeout=60.0, what='the foreign loop to run')
    out = tmp_path / 'out'
    assert main(['--duration', '2', '--rate', '100', '--output-dir', str(out), '--quiet',
                 '--no-plot']) == 0
    expected = tmp_path / 'expected.csv'
    write_csv(expected, simulate(Scenario(rate_hz=100.0, duration=2.0)))
    assert (out / 'results.csv').read_bytes() == expected.read_bytes()
    assert stop(processes) == [0, 0, 0, 0]


# -- 8. Bad files and directories: one line, before the run, nothing left behind ------------

@pytest.mark.parametrize('text, message', [
    ('/**:\n  ros__parameters:\n    rate_hz: fast\n', "'rate_hz' = 'fast' is invalid"),
    ('/**:\n  ros__parameters:\n    rate_hz: [500.0]\n', "'rate_hz' = [500.0] is invalid"),
    ('lockstep_clock:\n  ros__parameters:\n    duration: long\n',
     "'duration' = 'long' is invalid: must be a number"),
    ('lockstep_clock:\n  ros__parameters:\n    colour: 1\n',
     "node 'lockstep_clock' has no parameters ['colour']"),
    ('lockstep_clock:\n  ros__parameters:\n    retry_period: -5.0\n', "'retry_period' = -5.0"),
    ('lockstep_clock:\n  ros__parameters:\n    retry_period: 1.0e-12\n',
     "'retry_period' = 1e-12 is invalid: must be >= 0.001 s (each retry queries the ROS graph"),
    ('lockstep_clock:\n  ros__parameters:\n    sync_topics: [a]\n', 'is set by run_scenario'),
    ('plant:\n  ros__parameters:\n    a: 1\n    a: 2\n', "duplicate key 'a'"),
    ('plant:\n  ros__parameters: {}\nplant:\n  ros__parameters: {}\n', 'duplicate key'),
])
def test_8_bad_parameter_files_are_one_line_errors(tmp_path, capsys, text, message):
    out = tmp_path / 'out'
    assert main(['--params-file', str(write(tmp_path, text)), '--output-dir', str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and 'Traceback' not in err
    assert not (out / 'results.csv').exists()


def test_8_non_utf8_file_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / 'p.yaml'
    path.write_bytes(b'plant:\n  ros__parameters:\n    x: "\xff"\n')
    assert main(['--params-file', str(path)]) == 2
    assert 'not UTF-8' in capsys.readouterr().err


@pytest.mark.parametrize('make, message', [
    (lambda out: (out / 'summary.json').mkdir(parents=True), 'is a directory'),
    (lambda out: out.write_text('a file'), 'not a directory'),
])
def test_8_unwritable_outputs_are_refused_before_the_run(tmp_path, capsys, make, message):
    out = tmp_path / 'out'
    make(out)
    assert main(['--duration', '1', '--rate', '100', '--output-dir', str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and 'Traceback' not in err
    assert not (out / 'results.csv').exists() if out.is_dir() else True


def test_8_no_plot_removes_an_old_figure(tmp_path):
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'results.png').write_bytes(b'an old figure')
    assert main(['--duration', '0.5', '--rate', '100', '--output-dir', str(out), '--quiet',
                 '--no-plot']) == 0
    assert not (out / 'results.png').exists()
    assert (out / 'results.csv').exists() and not list(out.glob('*.partial'))


# -- 9. Limits that would disable safety are refused -----------------------------------------

def test_9_an_input_timeout_that_disables_stale_detection_is_refused(ros):
    node = ros.node(ControllerNode(context=ros.context))
    result = node.set_parameters([Parameter('input_timeout', value=1.0e12)])[0]
    assert not result.successful and 'must be <= 10 s' in result.reason
    result = node.set_parameters([Parameter('rate_hz', value=1.0e-6)])[0]
    assert not result.successful and result.reason.startswith("parameter 'rate_hz'")
    result = node.set_parameters([Parameter('magnitude_limit', value=1.0e300)])[0]
    assert not result.successful and 'must be <= 1e+12' in result.reason


def test_9_a_stall_timeout_that_disables_stall_detection_is_refused(ros):
    with pytest.raises(ParameterError, match="'stall_timeout' = 1000000000000.0 is invalid: "
                                             'must be <= 3600'):
        ros.node(LockstepClock(context=ros.context, parameter_overrides=[
            Parameter('stall_timeout', value=1.0e12)]))


# -- 10. The schedule can be changed the way ros2 param load does it ------------------------

def test_10_a_schedule_loaded_like_ros2_param_load_takes_effect(ros, tmp_path):
    plant = ros.node(PlantNode(context=ros.context, parameter_overrides=sim_params()))
    driver = ros.node(Driver(ros.context))
    executor = ros.executor(plant, driver)
    client = AsyncParameterClient(driver, 'plant')
    spin_until(executor, client.services_are_ready, what='parameter services')
    path = write(tmp_path, 'plant:\n  ros__parameters:\n'
                 '    schedule_times: [0.0, 5.0, 10.0]\n    schedule_a: [-1.0, -2.0, -3.0]\n'
                 '    schedule_b: [1.0, 2.0, 3.0]\n')
    future = client.load_parameter_file(str(path))  # what `ros2 param load /plant F` calls
    spin_until(executor, future.done, what='the parameters to be set')
    assert all(result.successful for result in future.result().results)
    assert plant.schedule.schedule_times == (0.0, 5.0, 10.0)
    assert plant.schedule.schedule_b == (1.0, 2.0, 3.0)


def test_10_one_array_at_a_time_is_staged_until_the_arrays_agree(ros):
    plant = ros.node(PlantNode(context=ros.context, parameter_overrides=sim_params(
        diagnostics_period=0.1)))
    driver = ros.node(Driver(ros.context))
    reports = Reports(driver)
    executor = ros.executor(plant, driver)
    assert plant.set_parameters([Parameter('schedule_times', value=[0.0, 1.0, 2.0])])[0] \
        .successful
    assert plant.schedule.schedule_times == (0.0, 20.0)  # the old schedule stays in force
    status = reports.wait(executor, 'plant: plant simulation',
                          lambda s: 'staged' in s.message, 'of the staged change')
    assert status.level == WARN
    assert plant.set_parameters([Parameter('schedule_a', value=[-1.0, -1.0, -1.0])])[0] \
        .successful
    assert plant.set_parameters([Parameter('schedule_b', value=[1.0, 1.0, 1.0])])[0].successful
    assert plant.schedule.schedule_times == (0.0, 1.0, 2.0)


# -- 11. The plant does not trust a dead controller -----------------------------------------

def test_11_a_stale_control_makes_the_plant_apply_zero_and_report_error(ros):
    plant = ros.node(PlantNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, input_timeout=0.05, diagnostics_period=0.1,
        schedule_times=[0.0], schedule_a=[-1.0], schedule_b=[2.0])))
    driver = ros.node(Driver(ros.context, publish_to=('control',), listen_to=('plant_output',)))
    reports = Reports(driver)
    executor = ros.executor(plant, driver)
    spin_until(executor, lambda: driver.pubs['control'].get_subscription_count() > 0,
               what='the plant to subscribe')
    driver.publish('control', 1.0)
    spin_until(executor, lambda: plant.inputs[0].received == 1, what='the control sample')
    outputs = []
    for k in range(1, 13):
        advance_clock(executor, driver, plant, k * 10_000_000)
        spin_until(executor, lambda: len(driver.received['plant_output']) >= k, what='y')
        outputs.append(driver.received['plant_output'][-1])
    # Ticks 1..5 hold u = 1 (the sample arrived at t = 0: up to 0.05 s old); later, u = 0.
    y = 0.0
    for k, published in enumerate(outputs, start=1):
        y = zoh_step(-1.0, 2.0, y, 1.0 if k <= 5 else 0.0, 0.01)
        assert published == pytest.approx(y, abs=1e-15), k
    status = reports.wait(executor, 'plant: plant simulation', lambda s: s.level == ERROR,
                          'at ERROR')
    assert 'control stale' in status.message and 'applying u = 0' in status.message


# -- 12. Long runs: progress, and flat memory ------------------------------------------------

def test_12_a_very_long_run_reports_progress_and_stops_cleanly(processes, tmp_path):
    process = subprocess.Popen(
        [sys.executable, '-m', 'direct_str_ros.tools.scenario', '--duration', '1e9',
         '--output-dir', str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    processes.append(process)
    lines = read_until(process.stderr, lambda line: line.startswith('[run_scenario] t ='),
                       timeout=60.0)
    assert '1e+09 s' in lines[-1]
    assert stop([process]) == [130]
    assert not (tmp_path / 'results.csv').exists() and not list(tmp_path.glob('*.partial'))


def test_12_the_results_stream_keeps_a_bounded_figure_and_streams_the_csv(tmp_path):
    stream = ResultsStream(tmp_path / 'results.csv', rms_from=0.0)
    for k in range(1, 10 * PLOT_POINTS + 1):
        stream.add((k * 0.002, 1.0, 0.5, 0.5, 0.0, 0.1, -0.2, 1.1))
        assert stream.plot_rows < 2 * PLOT_POINTS
    stream.finish()
    assert len((tmp_path / 'results.csv').read_text().splitlines()) == 10 * PLOT_POINTS + 1
    figure = stream.plot_columns()
    assert PLOT_POINTS // 2 <= figure['time'].size < 2 * PLOT_POINTS
    assert np.all(np.diff(figure['time']) > 0)
    assert math.isclose(stream.summary()['rms_tracking_error'], 0.0, abs_tol=0.0)
