"""The suite's hang watcher: a hung test's native stacks once, lines taken however they come."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

from direct_str_ros.tools.processes import read_until
import pytest

from native_stacks import RunningTest  # noqa: I100 (the suite's own, beside this file)

WATCHER = str(Path(__file__).with_name('native_stacks.py'))
END = '--- end of native stacks ---'
#: A process stuck in native code holding the GIL (ctypes.PyDLL calls keep it), as a DDS
#: teardown is, that lets gdb attach as the suite's process does; it says when it is in there.
HUNG = (f'import ctypes, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); '
        'from native_stacks import allow_tracing; allow_tracing(); '
        'print("in", flush=True); ctypes.PyDLL(None).sleep(120)')


@pytest.mark.skipif(shutil.which('gdb') is None, reason='needs gdb')
def test_a_test_past_its_time_gets_every_threads_native_stack_once():
    hung = subprocess.Popen([sys.executable, '-c', HUNG], stdout=subprocess.PIPE, text=True)
    watcher = None
    try:
        assert read_until(hung.stdout, lambda line: line == 'in', timeout=90.0) == ['in']
        watcher = subprocess.Popen([sys.executable, WATCHER, str(hung.pid), '0.2'],
                                   stdin=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        watcher.stdin.write('start test_x.py::test_hung\n')
        watcher.stdin.flush()
        report = '\n'.join(read_until(watcher.stderr, lambda line: line == END, timeout=90.0))
        if 'ptrace: Operation not permitted' in report:
            pytest.skip('this machine lets no process trace another (ptrace refused)')
        assert (f'--- test_x.py::test_hung still running after 0.2 s: native stacks of process '
                f'{hung.pid} ---') in report
        assert 'sleep' in report  # libc's sleep, under the Python frames of the native call
        assert 'Thread 1' in report
        watcher.stdin.close()  # the run ends: so does the watcher, with nothing more
        assert watcher.wait(timeout=30) == 0
        assert os.read(watcher.stderr.fileno(), 65536) == b''
    finally:
        hung.kill()
        hung.wait()
        if watcher is not None and watcher.poll() is None:
            watcher.kill()
            watcher.wait()


def test_lines_are_taken_however_the_reads_cut_them():
    running = RunningTest()
    running.feed(b'start a.py::t1\nend\nstart a.py::t2\nend\n')  # a test's end, the next start
    assert (running.test, running.starts) == (None, 2)
    running.feed(b'start a.py::t3\nen')
    assert (running.test, running.starts) == ('a.py::t3', 3)
    running.feed(b'd\nstart b.py::t[x y]\n')  # a line cut between reads; a space in an id
    assert (running.test, running.starts) == ('b.py::t[x y]', 4)
    running.feed(b'end')  # not a line until its newline comes
    assert running.test == 'b.py::t[x y]'
    running.feed(b'\n')
    assert running.test is None


def test_the_watcher_ends_with_its_input_and_reports_nothing_between_tests():
    idle = subprocess.Popen(['sleep', '60'])  # (a pid it could attach to, never the suite's)
    watcher = subprocess.Popen([sys.executable, WATCHER, str(idle.pid), '0'],
                               stdin=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = watcher.communicate('start a\nend\nstart b\nend\n', timeout=30)
        assert (watcher.returncode, err) == (0, '')
    finally:
        for process in (watcher, idle):
            if process.poll() is None:
                process.kill()
                process.wait()
