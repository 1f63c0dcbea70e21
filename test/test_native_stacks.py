"""The suite's hang watcher prints a hung test's native stacks once, and nothing for the rest."""

import os
from pathlib import Path
import select
import shutil
import subprocess
import sys
import time

import pytest

WATCHER = str(Path(__file__).with_name('native_stacks.py'))
#: A process stuck in native code holding the GIL (ctypes.PyDLL calls keep it), as a DDS
#: teardown is; it says when it is in there.
HUNG = 'import ctypes, sys; print("in", flush=True); ctypes.PyDLL(None).sleep(120)'


def read_until(stream, marker: str, timeout: float = 90.0) -> str:
    """Return what ``stream`` gives up to ``marker``; fail after ``timeout`` wall seconds."""
    text, deadline = '', time.monotonic() + timeout
    while marker not in text:  # (unbuffered reads: select() sees all that is not read yet)
        remaining = deadline - time.monotonic()
        assert remaining > 0, f'no {marker!r} within {timeout:g} s; got: {text!r}'
        if select.select([stream], [], [], remaining)[0]:
            data = os.read(stream.fileno(), 65536)
            assert data, f'the stream ended before {marker!r}; got: {text!r}'
            text += data.decode()
    return text


@pytest.mark.skipif(shutil.which('gdb') is None, reason='needs gdb')
def test_a_test_past_its_time_gets_every_threads_native_stack_once():
    hung = subprocess.Popen([sys.executable, '-c', HUNG], stdout=subprocess.PIPE, text=True)
    watcher = None
    try:
        assert read_until(hung.stdout, 'in\n') == 'in\n'
        watcher = subprocess.Popen([sys.executable, WATCHER, str(hung.pid), '0.2'],
                                   stdin=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        watcher.stdin.write('start test_x.py::test_hung\n')
        watcher.stdin.flush()
        report = read_until(watcher.stderr, '--- end of native stacks ---')
        assert (f'--- test_x.py::test_hung still running after 0.2 s: native stacks of process '
                f'{hung.pid} ---') in report
        assert 'sleep' in report  # libc's sleep, under the Python frames of the native call
        assert 'Thread 1' in report
        assert report.endswith('--- end of native stacks ---\n')
        watcher.stdin.close()  # the run ends: so does the watcher, with nothing more
        assert watcher.wait(timeout=30) == 0
        assert os.read(watcher.stderr.fileno(), 65536) == b''
    finally:
        hung.kill()
        hung.wait()
        if watcher is not None and watcher.poll() is None:
            watcher.kill()
            watcher.wait()


def test_tests_that_end_in_time_get_no_report():
    # (lines that come together, as a test's end and the next start do, are each seen)
    watcher = subprocess.Popen([sys.executable, WATCHER, '1', '0.5'], stdin=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        watcher.stdin.write('start a\nend\nstart b\nend\n')
        watcher.stdin.flush()
        # past the time a test may take, the input still open: nothing is running
        assert not select.select([watcher.stderr], [], [], 1.5)[0]
        out, err = watcher.communicate(timeout=30)
        assert (watcher.returncode, err) == (0, '')
    finally:
        if watcher.poll() is None:
            watcher.kill()
            watcher.wait()
