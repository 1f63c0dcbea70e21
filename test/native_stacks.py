"""
Print every thread's native stack of a process whose test has run too long (gdb).

faulthandler's dump, which the suite's watchdog prints before it ends a hung run, shows the
Python threads only, and a hang inside DDS is in the threads it does not show (Fast DDS's
own, holding or waiting for the mutex the main thread waits for). This watcher, a separate
process that imports nothing of ROS, is told on its standard input when each test starts
(``start NODEID``) and ends (``end``); if one has not ended after the given seconds, it
attaches gdb to the process once and prints all threads' backtraces to its standard error
(the run's). It ends when its input closes, i.e. with the run however that ends::

    python native_stacks.py PID SECONDS
"""

import os
import select
import shutil
import subprocess
import sys
import time
from typing import Optional, TextIO

#: gdb's own bound: attaching and walking a hundred threads takes a few seconds.
GDB_TIMEOUT = 60.0


def backtraces(pid: int) -> str:
    """
    Return every thread's backtrace of process ``pid``, or why there is none.

    :param pid: the process
    :return: gdb's output, or a line saying what went wrong
    """
    gdb = shutil.which('gdb')
    if gdb is None:
        return 'no gdb on this machine: no native stacks'
    try:
        result = subprocess.run(
            [gdb, '--batch', '--nx', '-p', str(pid), '-ex', 'set pagination off',
             '-ex', 'thread apply all backtrace'],
            capture_output=True, text=True, timeout=GDB_TIMEOUT, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return f'gdb did not finish within {GDB_TIMEOUT:g} s'
    return result.stdout + result.stderr


def watch(pid: int, seconds: float, commands: int, report: TextIO) -> None:
    """
    Follow the tests' starts and ends on ``commands``; report a test past ``seconds`` once.

    :param pid: the process running the tests
    :param seconds: how long a test may run before its native stacks are printed
    :param commands: a file descriptor giving lines ``start NODEID`` and ``end`` (read
        unbuffered: select() must not miss a line already read into a buffer); its end ends
        the watch
    :param report: where the stacks go
    """
    test: Optional[str] = None
    started = 0.0
    reported = False
    pending = b''
    while True:
        wait = None if test is None or reported else max(0.0, started + seconds - time.monotonic())
        if select.select([commands], [], [], wait)[0]:
            data = os.read(commands, 65536)
            if not data:
                return
            *lines, pending = (pending + data).split(b'\n')
            for line in lines:
                word, _, rest = line.decode(errors='replace').partition(' ')
                if word == 'start':
                    test, started, reported = rest, time.monotonic(), False
                elif word == 'end':
                    test = None
        elif test is not None and not reported:
            reported = True
            report.write(f'\n--- {test} still running after {seconds:g} s: native stacks of '
                         f'process {pid} ---\n{backtraces(pid)}\n--- end of native stacks ---\n')
            report.flush()


if __name__ == '__main__':
    watch(int(sys.argv[1]), float(sys.argv[2]), sys.stdin.fileno(), sys.stderr)
