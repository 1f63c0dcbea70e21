"""An executable's clean-up is bounded (a native hang ends it, stacks shown); stops go in turn."""

import os
import signal
import subprocess
import sys

from direct_str_ros.tools.processes import stop

#: A clean-up stuck in native code that holds the GIL, as rclpy's teardown stuck in Fast DDS
#: is (ctypes.PyDLL calls keep the GIL), inside the watchdog.
HANG = """
import ctypes
from direct_str_ros.nodes.executors import teardown_watchdog
with teardown_watchdog(0.5):
    ctypes.PyDLL(None).sleep(120)
print('not reached')
"""

IN_TIME = """
import time
from direct_str_ros.nodes.executors import teardown_watchdog
with teardown_watchdog(0.5):
    pass
time.sleep(1.5)  # past the bound, outside the block: the watchdog is gone
print('done')
"""

#: A node executable (the plant's main, its loop stopped after the first spin) whose rclpy
#: teardown hangs holding the GIL.
NODE = """
import ctypes, sys
import direct_str_ros.nodes.executors as executors
from direct_str_ros.nodes.plant_node import PlantNode
executors.TEARDOWN_TIMEOUT = 1.0
PlantNode.destroy_node = lambda node: ctypes.PyDLL(None).sleep(120)
sys.exit(executors.run_node(PlantNode, ['--ros-args', '-r', '__ns:=/teardown'],
                            until=lambda node: True))
"""


def run(program: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-c', program], capture_output=True, text=True,
                          timeout=90, env=dict(os.environ))


def test_a_clean_up_hanging_in_native_code_ends_the_process_with_its_stack():
    result = run(HANG)
    assert result.returncode == -signal.SIGALRM, result
    assert 'Timeout (0:00:00.500000)!' in result.stderr
    assert 'File "<string>", line 5' in result.stderr  # where it hung
    assert 'not reached' not in result.stdout


def test_a_clean_up_in_time_leaves_the_process_alone():
    result = run(IN_TIME)
    assert (result.returncode, result.stdout, result.stderr) == (0, 'done\n', '')


def test_a_node_whose_rclpy_teardown_hangs_exits_within_the_bound():
    result = run(NODE)
    assert result.returncode == -signal.SIGALRM, result
    assert 'Timeout (0:00:01)!' in result.stderr
    assert 'in close_all' in result.stderr and 'in serve_nodes' in result.stderr


#: A process that, on SIGINT, notes when its clean-up begins and ends in a shared file.
CLEAN_UP = """
import signal, sys, time
def interrupted(signum, frame):
    with open(sys.argv[2], 'a') as log:
        log.write(sys.argv[1] + ' begins\\n')
    time.sleep(0.3)  # a clean-up that takes a while
    with open(sys.argv[2], 'a') as log:
        log.write(sys.argv[1] + ' ends\\n')
    sys.exit(0)
signal.signal(signal.SIGINT, interrupted)
print('ready', flush=True)
time.sleep(120)
"""


def test_processes_are_stopped_one_after_another_the_last_started_first(tmp_path):
    log = tmp_path / 'log'
    processes = [subprocess.Popen([sys.executable, '-c', CLEAN_UP, name, str(log)],
                                  stdout=subprocess.PIPE, text=True) for name in 'abc']
    try:
        assert [process.stdout.readline() for process in processes] == ['ready\n'] * 3
        assert stop(processes) == [0, 0, 0]
    finally:
        for process in processes:
            process.kill()
            process.wait()
    # each interrupted only once the one before has exited: no clean-ups overlapping
    assert log.read_text().split('\n')[:-1] == [
        'c begins', 'c ends', 'b begins', 'b ends', 'a begins', 'a ends']
