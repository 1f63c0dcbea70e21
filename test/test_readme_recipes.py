"""
README's terminal recipes on wall-clock time, run as written, one terminal per line.

Each line is run by bash as it stands in README, with a ``ros2`` on the PATH that does what
``ros2 run direct_str_ros EXE ARGS`` does for an install (execute the package's ``EXE``), so
nothing is rewritten; between the terminals there are pauses. The checks wait (bounded) for
explicit conditions, never for time to pass.
"""

import math
import os
from pathlib import Path
import re
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from direct_str_ros.core.reference_signal import ReferenceSignalConfig
from direct_str_ros.tools.processes import stop
from direct_str_ros.tools.scenario import NODES
from helpers import Driver, spin_until
import pytest
from std_msgs.msg import Float64

REPO = Path(__file__).resolve().parents[1]
SHIM = """#!/bin/bash
# ros2 run direct_str_ros EXE ARGS, for the tests: execute the package's EXE
if [ "$1" != run ] || [ "$2" != direct_str_ros ]; then
  echo "test ros2: only 'ros2 run direct_str_ros EXE' is provided" >&2; exit 2
fi
exe=$3; shift 3
exec "{bin}/$exe" "$@"
"""


def readme_blocks(heading: str, language: str) -> list[str]:
    """Return the code blocks of one README section (up to the next heading), in order."""
    text = (REPO / 'README.md').read_text()
    start = text.index(heading + '\n')
    following = re.search(r'\n#{2,3} ', text[start + len(heading):])
    section = text[start:start + len(heading) + (following.start() if following else len(text))]
    return re.findall(rf'```{language}\n(.*?)```', section, re.S)


@pytest.fixture
def terminal(tmp_path, processes):
    """Return ``open(line, env)``: a bash "terminal" running one README line in ``tmp_path``."""
    shims = tmp_path / 'bin'
    shims.mkdir()
    (shims / 'ros2').write_text(SHIM.format(bin=Path(sys.executable).parent))
    (shims / 'ros2').chmod(0o755)
    environment = dict(os.environ, PATH=f'{shims}:{os.environ["PATH"]}')

    def open_terminal(line: str, **variables: str) -> subprocess.Popen:
        process = subprocess.Popen(['bash', '-c', line], cwd=tmp_path, text=True,
                                   env=dict(environment, **variables),
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        processes.append(process)
        return process
    return open_terminal


@pytest.mark.slow
def test_nodes_started_apart_wait_for_one_start_time_and_count_from_it(ros, terminal,
                                                                       processes):
    (block,) = [block for block in readme_blocks('### Four processes on wall-clock time', 'bash')
                if 'start_time' in block]
    first, *commands = [line for line in block.splitlines() if line.strip()]
    assert first.startswith('export S=') and len(commands) == 4
    start = float(subprocess.run(['bash', '-c', first], capture_output=True, text=True,
                                 timeout=10, check=True).stdout)
    waiting: set[str] = set()
    arrivals: list[tuple[float, float]] = []  # (wall time of arrival, command)

    def keep(message: DiagnosticArray) -> None:
        for status in message.status:
            if status.message == 'not started yet (start_time)':
                waiting.add(status.name.split(':')[0])

    driver = ros.node(Driver(ros.context, listen_to=('/controller/gain_r',)))
    driver.create_subscription(DiagnosticArray, '/diagnostics', keep, 10)
    driver.create_subscription(Float64, '/reference',
                               lambda m: arrivals.append((time.time(), m.data)), 100)
    executor = ros.executor(driver)
    for command in commands:
        terminal(command, S=repr(start))
        time.sleep(0.5)  # a pause between terminals; the recipe must not depend on it
    spin_until(executor, lambda: waiting == set(NODES), timeout=60.0,
               what='every node to report that it waits for start_time')
    spin_until(executor, lambda: len(arrivals) >= 50, timeout=60.0,
               what='50 command samples after start_time')
    spin_until(executor, lambda: any(k != 0.0 for k in driver.received['/controller/gain_r']),
               timeout=30.0, what='the controller to adapt')
    assert stop(processes) == [0, 0, 0, 0], [p.stdout.read() for p in processes]
    # Nothing before start_time (the nodes were started about 15 s before it), and the
    # generator's time counts from it: its first command is r(t) at a t between 0 and the
    # sample's arrival after start_time (which leaves the arcsine one branch: a quarter
    # period of the command is 2.6 s; the generator's first tick within 2 s of the start).
    (received, command), config = arrivals[0], ReferenceSignalConfig()
    assert start <= received < start + 2.0
    since_start = math.asin((command - config.offset) / config.amplitude) / \
        config.angular_frequency
    assert 0.0 <= since_start <= received - start, (since_start, received - start)


def loops_recipe(directory, block):
    """Write README's loops file into ``directory``; return one of its bash blocks' lines."""
    heading = '### Several loops side by side'
    (loops,) = readme_blocks(heading, 'yaml')
    (directory / 'loops.yaml').write_text(loops)
    text = readme_blocks(heading, 'bash')[block]
    return [line for line in text.splitlines() if line.strip()]


def test_a_namespaced_loop_runs_as_separate_processes_from_the_shared_file(
        ros, terminal, processes, tmp_path):
    commands = loops_recipe(tmp_path, 1)
    assert len(commands) == 4 and all('__ns:=/loop_2' in line for line in commands)
    driver = ros.node(Driver(ros.context, listen_to=('/loop_2/controller/gain_r',)))
    executor = ros.executor(driver)
    for command in commands:
        terminal(command)
        time.sleep(0.5)
    # loop 2's plant (b = -1) and controller (sign_b = -1): k_r goes towards b_m/b = -1.5
    # (with the root plant and sign_b = +1 it would go towards 1.5/1.2 > 0)
    gains = driver.received['/loop_2/controller/gain_r']
    spin_until(executor, lambda: gains and gains[-1] < -0.05, timeout=90.0,
               what='k_r of loop 2 to adapt below -0.05')
    assert stop(processes) == [0, 0, 0, 0], [p.stdout.read() for p in processes]
    assert all(gain <= 0.0 for gain in gains)


def test_each_loop_runs_in_a_process_of_its_own_with_its_samples_by_call(
        ros, terminal, processes, tmp_path):
    commands = loops_recipe(tmp_path, 2)
    assert [line.split()[3] for line in commands] == ['loop', 'loop']
    driver = ros.node(Driver(ros.context, listen_to=('/loop_1/controller/gain_r',
                                                     '/loop_2/controller/gain_r')))
    executor = ros.executor(driver)
    for command in commands:
        terminal(command)
        time.sleep(0.5)
    # each loop's own plant: k_r towards b_m/b = 0.75 in loop 1, -1.5 in loop 2
    gains = driver.received
    spin_until(executor, lambda: gains['/loop_1/controller/gain_r']
               and gains['/loop_1/controller/gain_r'][-1] > 0.05
               and gains['/loop_2/controller/gain_r']
               and gains['/loop_2/controller/gain_r'][-1] < -0.05, timeout=90.0,
               what='k_r of loop 1 to adapt above 0.05 and of loop 2 below -0.05')
    # the four nodes of each process: their names, and no subscription between them
    names = {f'/{loop}/{node}' for loop in ('loop_1', 'loop_2') for node in NODES}
    spin_until(executor, lambda: names <= set(driver.get_fully_qualified_node_names()),
               timeout=30.0, what=f'the nodes {sorted(names)} in the graph')
    data = [f'/{loop}/{topic}' for loop in ('loop_1', 'loop_2')
            for topic in ('reference', 'model_output', 'plant_output', 'control')]
    spin_until(executor, lambda: sum(driver.count_subscribers(topic) for topic in data) == 0,
               timeout=30.0, what="no subscription on the loops' data topics")
    assert stop(processes) == [0, 0], [p.stdout.read() for p in processes]
