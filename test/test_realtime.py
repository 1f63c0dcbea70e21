"""Real-time scheduling: applied where permitted, refused with the reason where not."""

import errno
import os
from pathlib import Path
import subprocess
import sys

from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes import realtime
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.tools.processes import read_until, start_node, stop
from helpers import sim_params
import pytest


def refuse(*args):
    """Stand in for a sched_setscheduler the system does not permit."""
    raise PermissionError(errno.EPERM, os.strerror(errno.EPERM))


def test_a_priority_that_is_not_permitted_is_refused_with_the_reason(monkeypatch):
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    with pytest.raises(realtime.RealtimeError, match="'realtime_priority' = 50: SCHED_FIFO is "
                                                     'not permitted here: it needs '
                                                     'CAP_SYS_NICE or an rtprio limit of at '
                                                     'least 50'):
        realtime.apply_realtime(50, -1, False)


def test_a_node_asked_for_what_is_not_permitted_does_not_start(ros, monkeypatch):
    monkeypatch.setattr(os, 'sched_setscheduler', refuse)
    with pytest.raises(ParameterError, match="'realtime_priority' = 20 is invalid: SCHED_FIFO "
                                             'is not permitted'):
        PlantNode(context=ros.context, parameter_overrides=sim_params(realtime_priority=20))


@pytest.mark.parametrize('name, value, message', [
    ('realtime_priority', 99, 'realtime_priority out of range. Min: 0, Max: 98'),
    ('cpu', 64, 'must be -1 or one of the CPUs this process may use'),
])
def test_impossible_settings_are_refused(ros, name, value, message):
    with pytest.raises(Exception, match=message):
        PlantNode(context=ros.context, parameter_overrides=sim_params(**{name: value}))


def test_nothing_asked_for_changes_nothing():
    before = os.sched_getscheduler(0), os.sched_getaffinity(0)
    assert realtime.apply_realtime(0, -1, False) == []
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO and mlockall need root here')
def test_a_node_process_runs_fifo_pinned_and_locked(processes):
    cpu = max(os.sched_getaffinity(0))
    process = start_node('plant', '-r', '__ns:=/realtime', '-p', 'realtime_priority:=10',
                         '-p', f'cpu:={cpu}', '-p', 'lock_memory:=true')
    processes.append(process)
    read_until(process.stdout, lambda line: 'real-time: memory locked, pinned to CPU '
               f'{cpu}, SCHED_FIFO priority 10' in line, timeout=60.0)
    threads = [int(task.name) for task in Path(f'/proc/{process.pid}/task').iterdir()]
    assert len(threads) > 1  # DDS's and the executor's threads too
    assert all(os.sched_getscheduler(thread) == os.SCHED_FIFO for thread in threads)
    assert all(os.sched_getparam(thread).sched_priority == 10 for thread in threads)
    assert all(os.sched_getaffinity(thread) == {cpu} for thread in threads)
    status = Path(f'/proc/{process.pid}/status').read_text()
    locked = next(line for line in status.splitlines() if line.startswith('VmLck:'))
    assert int(locked.split()[1]) > 0
    assert stop([process]) == [0]


@pytest.mark.skipif(os.geteuid() != 0, reason='SCHED_FIFO needs root here')
def test_normal_scheduling_undoes_the_priority_in_every_thread():
    program = ('import os, threading, time\n'
               'from pathlib import Path\n'
               'from direct_str_ros.nodes import realtime\n'
               'threading.Thread(target=time.sleep, args=(5,), daemon=True).start()\n'
               'realtime.apply_realtime(10, -1, False)\n'
               'tasks = [int(t.name) for t in Path("/proc/self/task").iterdir()]\n'
               'fifo = {os.sched_getscheduler(t) for t in tasks}\n'
               'realtime.normal_scheduling()\n'
               'other = {os.sched_getscheduler(t) for t in tasks}\n'
               'print(len(tasks), fifo == {os.SCHED_FIFO}, other == {os.SCHED_OTHER})\n')
    result = subprocess.run([sys.executable, '-c', program], capture_output=True, text=True,
                            timeout=60, check=True)
    assert result.stdout.split() == ['2', 'True', 'True'], result.stdout + result.stderr
