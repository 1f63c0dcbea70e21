"""
The controller's gain store against strange files, other writers and interrupted saves.

A gain store is read only if it is a regular file of bounded size: a FIFO, a device (a
symlink to ``/dev/zero``), a directory or a huge file is refused at configure with the
reason, in a real controller process. A store this controller did not write (other settings,
not a gain store, or changed by another writer since its last save) is never overwritten by
the periodic saves; ``~/save_gains`` overwrites it on the operator's word. A save keeps the
file's mode, and a start removes the stale temporary files of interrupted saves.
"""

import json
import os
from pathlib import Path
import resource
import stat
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.gain_store import (
    GainSettings, GainStoreError, load_gains, MAX_STORE_BYTES, remove_stale_temporaries,
    save_gains, StoreFileError)
from direct_str_ros.tools.processes import NODE_MODULES
from helpers import Driver, spin_until
import pytest
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

SETTINGS = GainSettings(1, 1.5, 1.5, '')
#: The address space a controller process may take in these tests: a read without bound
#: fails at once instead of filling the machine's memory (a controller needs about 0.8 GB).
ADDRESS_SPACE = 3 << 30


def controller_process(*ros_args: str) -> subprocess.Popen:
    """Start a controller process with a bounded address space; stdout and stderr as text."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, ADDRESS_SPACE))
    return subprocess.Popen(
        [sys.executable, '-m', NODE_MODULES['controller'], '--ros-args', *ros_args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, preexec_fn=limit)


def strange_store(kind: str, tmp_path: Path) -> Path:
    path = tmp_path / 'gains.json'
    if kind == 'fifo':
        os.mkfifo(path)
    elif kind == 'symlink to /dev/zero':
        path.symlink_to('/dev/zero')
    elif kind == 'directory':
        path.mkdir()
    elif kind == 'huge file':
        with open(path, 'wb') as file:
            file.truncate(4 << 30)  # sparse: 4 GiB of zeros, no disk used
    return path


@pytest.mark.parametrize('kind', ['fifo', 'symlink to /dev/zero', 'directory', 'huge file'])
def test_a_store_that_is_not_a_bounded_regular_file_is_refused_at_start(
        kind, tmp_path, processes):
    store = strange_store(kind, tmp_path)
    process = controller_process('-p', f'gain_store:={store}')
    processes.append(process)
    try:
        output, _ = process.communicate(timeout=60.0)  # it must not hang, nor read forever
    except subprocess.TimeoutExpired:
        process.kill()
        output, _ = process.communicate()
        raise AssertionError(f'the controller did not exit with a gain store {kind}: {output}')
    assert process.returncode == 2, output
    lines = [line for line in output.splitlines() if line.startswith('error: ')]
    assert len(lines) == 1, output
    assert f"'gain_store' = '{store}' is invalid: " in lines[0]
    assert 'Traceback' not in output


def test_reading_a_store_is_bounded_and_only_from_regular_files(tmp_path):
    path = tmp_path / 'gains.json'
    with open(path, 'wb') as file:
        file.truncate(MAX_STORE_BYTES + 1)
    with pytest.raises(StoreFileError, match=f'than a gain store can be .{MAX_STORE_BYTES} bytes'):
        load_gains(path, SETTINGS)
    path.unlink()
    path.symlink_to('/dev/zero')
    with pytest.raises(StoreFileError, match='not a regular file .a character device'):
        load_gains(path, SETTINGS)
    path.unlink()
    os.mkfifo(path)
    with pytest.raises(StoreFileError, match='not a regular file .a FIFO'):
        load_gains(path, SETTINGS)
    path.unlink()
    save_gains(path, 0.5, 1.5, SETTINGS)  # a store a symlink points to is read through it
    link = tmp_path / 'link.json'
    link.symlink_to(path)
    assert load_gains(link, SETTINGS) == (0.5, 1.5)
    assert issubclass(StoreFileError, GainStoreError)  # callers that catch one catch both


def test_a_save_keeps_the_mode_of_the_store_and_a_new_one_honours_the_umask(tmp_path):
    path = tmp_path / 'gains.json'
    old = os.umask(0o027)
    try:
        save_gains(path, 0.5, 1.5, SETTINGS)
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640  # 0666 without the umask's bits
    path.chmod(0o604)
    save_gains(path, 0.25, 1.5, SETTINGS)
    assert stat.S_IMODE(path.stat().st_mode) == 0o604
    assert load_gains(path, SETTINGS) == (0.25, 1.5)


def test_stale_temporary_files_of_the_store_are_removed_and_nothing_else(tmp_path):
    path = tmp_path / 'gains.json'
    stale = tmp_path / '.gains.json.k2x_9qaz'  # the pattern of an interrupted save
    fresh = tmp_path / '.gains.json.a1b2c3d4'  # may be a save in progress
    others = [tmp_path / name for name in (
        '.gains.json.k2x_9qaz.keep', '.gains.json.TOOLONG12', '.other.json.k2x_9qaz',
        'gains.json.k2x_9qaz')]
    for file in [stale, fresh, *others]:
        file.write_text('{')
    hour_ago = time.time() - 3600.0
    for file in [stale, *others]:
        os.utime(file, (hour_ago, hour_ago))
    (tmp_path / '.gains.json.dir12345').mkdir()
    os.utime(tmp_path / '.gains.json.dir12345', (hour_ago, hour_ago))
    assert remove_stale_temporaries(path) == [stale]
    assert not stale.exists() and fresh.exists() and all(file.exists() for file in others)
    assert (tmp_path / '.gains.json.dir12345').is_dir()


def test_the_controller_removes_stale_temporary_files_at_configure(ros, tmp_path):
    store = tmp_path / 'gains.json'
    stale = tmp_path / '.gains.json.zz99yy88'
    stale.write_text('{"format": "dire')  # a save killed mid-write
    os.utime(stale, (time.time() - 3600.0, time.time() - 3600.0))
    ros.node(ControllerNode(context=ros.context, parameter_overrides=[
        Parameter('gain_store', value=str(store))]))
    assert not stale.exists()


class StoreLoop:
    """Controllers on wall-clock time with a gain store, and the store reports they send."""

    def __init__(self, ros, store: Path, namespaces=('',)):
        self.nodes = [ros.node(ControllerNode(
            context=ros.context, namespace=namespace, parameter_overrides=[
                Parameter('rate_hz', value=100.0), Parameter('gain_store', value=str(store)),
                Parameter('gain_store_period', value=0.05),
                Parameter('diagnostics_period', value=0.05)])) for namespace in namespaces]
        self.driver = ros.node(Driver(ros.context))
        self.statuses: list[DiagnosticStatus] = []
        self.driver.create_subscription(
            DiagnosticArray, '/diagnostics', lambda msg: self.statuses.extend(
                s for s in msg.status if s.name.endswith('controller: adaptive control')), 50)
        self.executor = ros.executor(*self.nodes, self.driver)

    def wait_status(self, predicate, what: str) -> DiagnosticStatus:
        spin_until(self.executor, lambda: any(predicate(s) for s in self.statuses), what=what)
        return next(s for s in self.statuses if predicate(s))

    def save(self, namespace: str = '') -> Trigger.Response:
        client = self.driver.create_client(Trigger, f'{namespace}/controller/save_gains')
        spin_until(self.executor, client.service_is_ready, what='save_gains')
        future = client.call_async(Trigger.Request())
        spin_until(self.executor, future.done, what='the save_gains response')
        return future.result()


def store_warning(store: Path):
    return lambda s: s.level == DiagnosticStatus.WARN and str(store) in s.message and \
        'not overwritten' in s.message


@pytest.mark.parametrize('content', ['other settings', 'not a gain store'])
def test_a_store_this_controller_did_not_write_is_not_overwritten(ros, tmp_path, content):
    store = tmp_path / 'gains.json'
    if content == 'other settings':
        save_gains(store, 0.5, 0.5, GainSettings(1, 1.5, 1.5, 'a_m=-3 b_m=3'))
    else:
        store.write_text(json.dumps({'robot': 'calibration', 'offset': 0.1}))
    before = store.read_bytes()
    loop = StoreLoop(ros, store)
    assert loop.nodes[0].gains == (0.0, 0.0)  # started from the initial gains
    status = loop.wait_status(store_warning(store), 'the store WARN')
    assert '~/save_gains overwrites it' in status.message
    # several store periods later the periodic saves have still not touched it
    mark = len(loop.statuses)
    spin_until(loop.executor, lambda: sum(map(store_warning(store), loop.statuses[mark:])) >= 3,
               what='three more reports of the store WARN')
    assert store.read_bytes() == before
    response = loop.save()  # the operator's word
    assert response.success, response.message
    assert load_gains(store, SETTINGS) == (0.0, 0.0)
    mark = len(loop.statuses)
    spin_until(loop.executor, lambda: any('gain store' not in s.message
                                          for s in loop.statuses[mark + 1:]),
               what='a report without the store WARN')


def test_a_store_changed_by_another_writer_is_not_overwritten(ros, tmp_path):
    store = tmp_path / 'gains.json'
    loop = StoreLoop(ros, store)
    spin_until(loop.executor, store.exists, what='the first periodic save')
    save_gains(store, 9.0, 9.0, SETTINGS)  # another writer with the same settings
    before = store.read_bytes()
    status = loop.wait_status(store_warning(store), 'the store WARN')
    assert 'changed by another writer' in status.message
    mark = len(loop.statuses)
    spin_until(loop.executor, lambda: sum(map(store_warning(store), loop.statuses[mark:])) >= 3,
               what='three more reports of the store WARN')
    assert store.read_bytes() == before


def test_two_controllers_sharing_a_store_are_told(ros, tmp_path):
    store = tmp_path / 'gains.json'
    loop = StoreLoop(ros, store, namespaces=('/one', '/two'))
    status = loop.wait_status(store_warning(store), 'a store WARN from one of them')
    assert 'changed by another writer' in status.message
    # the one told stops writing (and keeps saying so); the other goes on saving, untold
    told = status.name.split(':')[0]
    assert told in ('one/controller', 'two/controller')
    other = 'two/controller' if told == 'one/controller' else 'one/controller'
    mark = len(loop.statuses)

    def reported():
        later = loop.statuses[mark:]
        return sum(s.name.startswith(told) and store_warning(store)(s) for s in later) >= 3 \
            and any(s.name.startswith(other) for s in later)
    spin_until(loop.executor, reported, what='more reports of both')
    latest = {s.name.split(':')[0]: s for s in loop.statuses}
    assert store_warning(store)(latest[told]) and not store_warning(store)(latest[other])


def test_a_node_refuses_a_huge_store_in_process(ros, tmp_path):
    store = tmp_path / 'gains.json'
    with open(store, 'wb') as file:
        file.truncate(MAX_STORE_BYTES + 1)
    with pytest.raises(ParameterError, match='larger than a gain store can be'):
        ControllerNode(context=ros.context, parameter_overrides=[
            Parameter('gain_store', value=str(store))])
