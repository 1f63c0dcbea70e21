"""
Nodes in processes of their own, started as ``ros2 run`` starts them, and stopped like Ctrl-C.

The benchmark and the tests use these, so a process is always started, read and stopped the
same way, with every wait bounded.
"""

import os
import selectors
import signal
import subprocess
import sys
import time
from typing import Callable, Optional

#: The node executables and the modules that run them.
NODE_MODULES = {
    'reference_generator': 'direct_str_ros.nodes.reference_generator_node',
    'reference_model': 'direct_str_ros.nodes.reference_model_node',
    'plant': 'direct_str_ros.nodes.plant_node',
    'controller': 'direct_str_ros.nodes.controller_node',
    'lockstep_clock': 'direct_str_ros.nodes.lockstep_clock_node',
    'loop': 'direct_str_ros.tools.loop',
}


def start_node(name: str, *ros_args: str, executor: Optional[str] = None,
               capture: bool = True) -> subprocess.Popen:
    """
    Start one node executable in a process of its own: ``NAME [--executor E] --ros-args ...``.

    :param name: the executable's name, a key of :data:`NODE_MODULES`
    :param ros_args: arguments after ``--ros-args``
    :param executor: the executor the process spins with (None: the executable's default)
    :param capture: capture stdout and stderr together as text (else both are discarded)
    :return: the process
    """
    command = [sys.executable, '-m', NODE_MODULES[name]]
    if executor is not None:
        command += ['--executor', executor]
    command += ['--ros-args', *ros_args]
    output = subprocess.PIPE if capture else subprocess.DEVNULL
    return subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT, text=True)


def stop(processes: list[subprocess.Popen], timeout: float = 15.0) -> list[int]:
    """
    Stop processes like Ctrl-C, one after another, the last started first.

    One at a time, as a user closes terminals: participants leaving all at once are what
    rclpy's teardown can deadlock on inside Fast DDS (docs/limits.md); once one has gone, the
    next is interrupted. The last started goes first (a run's clock or recorder, started
    after its nodes, before the nodes it waits for). A process that does not exit within
    ``timeout`` is killed; whatever stops this (an exception, Ctrl-C) kills those left. A
    node executable ends such a deadlock itself after
    :data:`~direct_str_ros.nodes.executors.TEARDOWN_TIMEOUT` s (killed by SIGALRM).

    :param processes: the processes
    :param timeout: seconds each may take to exit after SIGINT
    :return: their exit codes, in the order given (negative: killed by that signal)
    """
    try:
        for process in reversed(processes):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait()
    return [process.returncode for process in processes]


def read_until(stream, condition: Callable[[str], bool], timeout: float) -> list[str]:
    """
    Read lines from a text pipe until one satisfies ``condition``, for at most ``timeout`` s.

    :param stream: a process's ``stdout`` or ``stderr`` (a pipe, opened as text)
    :param condition: called with each line
    :param timeout: the bound on the wait, seconds
    :return: the lines read, the matching one last (what the pipe held beyond that line is
        not kept)
    :raises TimeoutError: if no line matched in time, or the stream ended first (the lines
        read so far are in the message)
    """
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    buffer = ''
    fd = stream.fileno()
    with selectors.DefaultSelector() as selector:
        selector.register(fd, selectors.EVENT_READ)
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not selector.select(remaining):
                raise TimeoutError(f'no matching line within {timeout:g} s; read: {lines}')
            chunk = os.read(fd, 65536).decode(errors='replace')
            if not chunk:
                raise TimeoutError(f'the stream ended without a matching line; read: {lines}')
            buffer += chunk
            *complete, buffer = buffer.split('\n')
            for line in complete:
                lines.append(line)
                if condition(line):
                    return lines
