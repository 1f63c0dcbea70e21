"""An executable's clean-up is bounded: a hang in native code ends the process, stacks shown."""

import os
import signal
import subprocess
import sys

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
