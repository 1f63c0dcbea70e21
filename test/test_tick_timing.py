"""Tick phase (``tick_offset``) and the per-tick timing log used by the benchmark."""

import subprocess
import sys

from direct_str_ros.core.reference_signal import ReferenceSignal, ReferenceSignalConfig
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.nodes.reference_generator_node import ReferenceGeneratorNode
from direct_str_ros.nodes.tick_log import load, TickLog
from helpers import advance_clock, Driver, sim_params, spin_until
import numpy as np
import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter


def test_ticks_fall_on_the_phased_grid(ros):
    plant = ros.node(PlantNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, tick_offset=0.003)))
    driver = ros.node(Driver(ros.context, listen_to=('plant_output',)))
    executor = ros.executor(plant, driver)
    advance_clock(executor, driver, plant, 3_000_000)
    assert plant.last_tick_ns == 3_000_000
    advance_clock(executor, driver, plant, 13_000_000)
    assert plant.last_tick_ns == 13_000_000
    assert plant.ticks == 2


@pytest.mark.parametrize('values, message', [
    ({'tick_offset': 0.01}, "'tick_offset' = 0.01 is invalid: must be in [0, 0.01) s"),
    ({'tick_offset': -0.001}, 'tick_offset'),
    ({'tick_offset': 0.001, 'lockstep': True}, 'must be 0 in lockstep mode'),
    ({'timing_log': '/nonexistent/dir/plant.npz'}, 'its directory must exist'),
])
def test_invalid_offset_is_refused(ros, values, message):
    with pytest.raises((ParameterError, ParameterException)) as caught:
        ros.node(PlantNode(context=ros.context,
                           parameter_overrides=sim_params(rate_hz=100.0, **values)))
    assert message in str(caught.value)


def test_timing_log_records_every_tick_and_is_written_at_destruction(ros, tmp_path):
    path = tmp_path / 'plant.npz'
    plant = PlantNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, timing_log=str(path)))
    driver = ros.node(Driver(ros.context, publish_to=('control',), listen_to=('plant_output',)))
    executor = ros.executor(plant, driver)
    try:
        for tick in range(1, 6):
            advance_clock(executor, driver, plant, tick * 10_000_000)
        published = list(driver.received['plant_output'])
    finally:
        executor.remove_node(plant)
        plant.destroy_node()  # writes the log
    log = load(path)
    assert log['started_ns'].size == 5
    assert np.all(np.diff(log['started_ns']) > 0)
    assert np.all(log['published_ns'] >= log['started_ns'])
    assert list(log['output'][:len(published)]) == published
    assert list(log['inputs']) == ['control']
    assert np.isnan(log['used']).all()  # no control was ever received
    assert float(log['rate_hz']) == 100.0
    assert int(log['callback_cpu_ns']) > 0


def test_tick_log_counts_ticks_beyond_its_capacity():
    log = TickLog(['a'], capacity=2)
    for k in range(3):
        log.record(k, k + 1, 0.5, [None])
    assert (log.count, log.dropped) == (2, 1)


#: Records 100,000 ticks into a log, and the same into np.zeros columns of its sizes, and
#: prints the page faults each took; in a fresh interpreter, whose allocator maps such
#: columns anew (one that reuses freed memory would map their pages itself, at allocation).
FAULTS_PROGRAM = """
import resource
import numpy as np
from direct_str_ros.nodes.tick_log import TickLog

def faults():
    return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt

ticks, used = 100_000, [0.25, None, 1.5]
log = TickLog(['a', 'b', 'c'], capacity=ticks)
log.record(0, 1, 0.5, used)  # (the interpreter's first-call allocations)
before = faults()
for k in range(1, ticks):
    log.record(k, k + 1, 0.5, used)
logged = faults() - before
columns = [np.zeros(ticks, dtype=np.int64), np.zeros(ticks, dtype=np.int64),
           np.zeros(ticks), np.zeros((ticks, 3))]
before = faults()
for k in range(ticks):
    columns[0][k], columns[1][k], columns[2][k] = k, k + 1, 0.5
    for column, value in enumerate(used):
        columns[3][k, column] = np.nan if value is None else value
print(log.count, logged, faults() - before)
"""


def test_recording_ticks_maps_no_new_memory():
    # The log's pages are mapped when it is made: a tick that first wrote to a page took a
    # page fault, which on a VM stalled the process for tens of milliseconds (issue 16).
    result = subprocess.run([sys.executable, '-c', FAULTS_PROGRAM], capture_output=True,
                            text=True, timeout=120, check=True)
    count, logged, unmapped = (int(word) for word in result.stdout.split())
    assert count == 100_000
    # the control: columns written the same way without being mapped first fault once a
    # page (48 bytes a tick: about 1170 pages), so this interpreter can show the difference
    assert unmapped > 1000, result.stdout
    assert logged < 100, f'{logged} page faults while recording {count} ticks'


def test_rate_change_keeps_the_phase_rule(ros):
    plant = ros.node(PlantNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, tick_offset=0.008)))
    result = plant.set_parameters([Parameter('rate_hz', value=200.0)])[0]
    assert not result.successful
    assert 'tick_offset' in result.reason


def test_nodes_started_apart_count_from_the_same_start_time(ros):
    # Two generators started at different moments with the same start_time publish the same
    # command at the same instant; neither ticks before it.
    first = ros.node(ReferenceGeneratorNode(context=ros.context, parameter_overrides=sim_params(
        rate_hz=100.0, start_time=0.5)))
    driver = ros.node(Driver(ros.context, listen_to=('reference', '/second/reference')))
    executor = ros.executor(first, driver)
    driver.publish_time(300_000_000)  # 0.3 s: the second starts here
    spin_until(executor, lambda: first.get_clock().now().nanoseconds == 300_000_000,
               what='the clock to reach 0.3 s')
    second = ros.node(ReferenceGeneratorNode(
        context=ros.context, namespace='second',
        parameter_overrides=sim_params(rate_hz=100.0, start_time=0.5)))
    executor.add_node(second)
    assert first.ticks == second.ticks == 0
    for k in range(50, 53):  # 0.50, 0.51, 0.52 s
        advance_clock(executor, driver, first, k * 10_000_000)
        if second.ticks < first.ticks:
            advance_clock(executor, driver, second, k * 10_000_000)
    signal = ReferenceSignal(ReferenceSignalConfig())
    assert first.ticks == second.ticks == 3
    spin_until(executor, lambda: all(len(v) >= 3 for v in driver.received.values()),
               what='samples of both')
    expected = [signal.value(t) for t in (0.0, 0.01, 0.02)]
    assert driver.received['reference'][:3] == expected
    assert driver.received['/second/reference'][:3] == expected


def test_start_time_is_refused_in_lockstep(ros):
    with pytest.raises((ParameterError, ParameterException), match='must be 0 in lockstep'):
        ros.node(PlantNode(context=ros.context, parameter_overrides=sim_params(
            lockstep=True, start_time=5.0)))
