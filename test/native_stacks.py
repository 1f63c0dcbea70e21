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

The process watched calls :func:`allow_tracing` first: where Yama restricts ptrace to a
process's ancestors, gdb, a child of the watcher, could not attach otherwise.
"""

import ctypes
import os
import select
import shutil
import signal
import subprocess
import sys
import time
from typing import Optional, TextIO

#: gdb's own bound: attaching and walking a hundred threads takes a few seconds.
GDB_TIMEOUT = 40.0
#: prctl's option and value that let any process of the user trace the caller (Yama).
PR_SET_PTRACER = 0x59616D61
PR_SET_PTRACER_ANY = ctypes.c_ulong(-1)


def allow_tracing() -> None:
    """Let the watcher's gdb attach to this process where Yama allows only ancestors."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PTRACER, PR_SET_PTRACER_ANY, 0, 0, 0)
    except (AttributeError, OSError):  # (no prctl: not Linux; without Yama it fails harmlessly)
        pass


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
        # gdb killed while attached can leave the process stopped, where no watchdog of its
        # own would ever end it
        try:
            os.kill(pid, signal.SIGCONT)
        except OSError:
            pass
        return f'gdb did not finish within {GDB_TIMEOUT:g} s'
    return result.stdout + result.stderr


class RunningTest:
    """
    The test running now, from the lines ``start NODEID`` and ``end`` fed in any pieces.

    A plain state machine, tested on its own: lines that come in one read (a test's end and
    the next one's start) are each taken, a line cut between two reads is taken whole.
    """

    def __init__(self) -> None:
        #: the running test's id, None between tests
        self.test: Optional[str] = None
        #: how many starts have been read (a new start makes a new test to watch)
        self.starts = 0
        self._pending = b''

    def feed(self, data: bytes) -> None:
        """
        Take what was read.

        :param data: bytes from the input, any part of any lines
        """
        *lines, self._pending = (self._pending + data).split(b'\n')
        for line in lines:
            word, _, rest = line.decode(errors='replace').partition(' ')
            if word == 'start':
                self.test = rest
                self.starts += 1
            elif word == 'end':
                self.test = None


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
    running = RunningTest()
    started = 0.0
    watched = reported = 0  # the start being timed, the last start reported
    while True:
        due = running.test is not None and reported != running.starts
        wait = max(0.0, started + seconds - time.monotonic()) if due else None
        if select.select([commands], [], [], wait)[0]:
            data = os.read(commands, 65536)
            if not data:
                return
            running.feed(data)
            if running.starts != watched:
                watched, started = running.starts, time.monotonic()
        elif due:
            reported = running.starts
            report.write(f'\n--- {running.test} still running after {seconds:g} s: native '
                         f'stacks of process {pid} ---\n{backtraces(pid)}\n'
                         '--- end of native stacks ---\n')
            report.flush()


if __name__ == '__main__':
    watch(int(sys.argv[1]), float(sys.argv[2]), sys.stdin.fileno(), sys.stderr)
