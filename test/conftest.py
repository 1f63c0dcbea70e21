"""
Test configuration: DDS on the loopback in a domain of its own; owned resources as fixtures.

Both variables must be set before rclpy creates a context, so they are set here, before any
test module is imported. Subprocesses started by the tests inherit them. Without a
``ROS_DOMAIN_ID`` from outside (``scripts/env.sh`` sets one it holds a lock on), the session
takes a free domain the same way, so that two test runs on one host never share one. The
compiled loop's cache is a directory of the session's own: the tests compile what they test
and leave nothing in the home directory.
"""

import atexit
import contextlib
import faulthandler
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile

from direct_str_ros.tools.domain import take_free_domain
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(take_free_domain())
os.environ['DIRECT_STR_ROS_CACHE'] = tempfile.mkdtemp(prefix='direct_str_ros_cache_')
atexit.register(shutil.rmtree, os.environ['DIRECT_STR_ROS_CACHE'], ignore_errors=True)


@pytest.fixture
def ros():
    """Yield a :class:`helpers.RosSession`; everything it owns is cleaned up afterwards."""
    from helpers import RosSession
    session = RosSession()
    try:
        yield session
    finally:
        session.close()


@pytest.fixture
def processes():
    """Yield a list to put started processes in; each is stopped (or killed) afterwards."""
    from direct_str_ros.tools.processes import stop
    started: list = []
    try:
        yield started
    finally:
        stop(started)


#: Wall seconds after which a test that has not ended is taken for a hang in native code:
#: pytest-timeout (pytest.ini, 300 s) interrupts Python, not a DDS call holding the GIL, so a
#: C watchdog prints every thread's Python stack and ends the run instead of letting it hang.
NATIVE_HANG = 360
#: Wall seconds after which the native stacks of a test still running are printed (gdb, by
#: ``native_stacks.py``): the threads faulthandler does not show, past pytest-timeout's bound
#: (a test only slow is not stopped by gdb) and with time for gdb before the watchdog ends
#: the run.
NATIVE_STACKS = 305
_watchdog_output = []
_native_watcher = []


def pytest_configure(config):
    """Keep the real standard error for the watchdogs (a test's own is captured)."""
    _watchdog_output.append(os.fdopen(os.dup(2), 'w'))
    from native_stacks import allow_tracing
    allow_tracing()
    _native_watcher.append(subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name('native_stacks.py')), str(os.getpid()),
         str(NATIVE_STACKS)], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
        stderr=_watchdog_output[0], text=True))


def pytest_unconfigure(config):
    """End the native-stack watcher: its input closes."""
    for watcher in _native_watcher:
        with contextlib.suppress(OSError):
            watcher.stdin.close()
        try:
            watcher.wait(timeout=10)
        except subprocess.TimeoutExpired:
            watcher.kill()
            watcher.wait()


def _tell_watcher(line: str) -> None:
    for watcher in _native_watcher:
        with contextlib.suppress(OSError):  # (a watcher gone is no reason to fail a test)
            watcher.stdin.write(line + '\n')
            watcher.stdin.flush()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Arm the native-hang watchdogs around each test (setup, call and teardown)."""
    faulthandler.dump_traceback_later(NATIVE_HANG, exit=True, file=_watchdog_output[0])
    _tell_watcher(f'start {item.nodeid}')
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        _tell_watcher('end')
