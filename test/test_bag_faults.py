"""
Bags where they cannot be written: a read-only filesystem, a full disk, a disk that fills.

The filesystems are real: a tmpfs mounted read-only, or a small one filled by the test or by
the recording itself (root mounts them; elsewhere these tests skip, saying so). What was
recorded before the disk filled must stay a bag that readers open: metadata.yaml written and
the MCAP file closed, read back here with the independent ``mcap`` reader and with
``rosbags``.
"""

import contextlib
import errno
import os
from pathlib import Path
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from direct_str_ros.tools.bag import BagError, BagRecorder, BagWriteError, check_bag_directory
from helpers import spin_until, tmpfs
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from std_msgs.msg import Float64
import yaml

BIN = Path(sys.executable).parent


def fill(directory: Path) -> None:
    """Fill the filesystem of ``directory`` with a file until it has no byte left."""
    with open(directory / 'filler', 'wb', buffering=0) as filler:
        block = b'\0' * 4096
        while True:
            try:
                filler.write(block)
            except OSError as error:
                assert error.errno == errno.ENOSPC, error
                break
    with open(directory / 'filler', 'ab', buffering=0) as filler:
        with contextlib.suppress(OSError):
            while filler.write(b'\0'):
                pass


def one_error_line(output: str, prefix: str) -> str:
    """Return the only line of ``output``, which must be an error starting with ``prefix``."""
    assert 'Traceback' not in output, output
    lines = output.splitlines()
    assert len(lines) == 1, output
    assert lines[0].startswith(prefix), output
    return lines[0]


def read_messages(directory: Path) -> list:
    """Every message of the bag's MCAP file as (log time, decoded), read with ``mcap``."""
    (path,) = directory.glob('*.mcap')
    with open(path, 'rb') as file:
        reader = make_reader(file, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None, 'the MCAP file was not closed'
        return [(message.log_time, decoded)
                for _, _, message, decoded in reader.iter_decoded_messages()]


def check_readable_bag(directory: Path, messages: int) -> list:
    """Check that the bag holds ``messages`` messages for every reader; return them."""
    assert sorted(p.name for p in directory.iterdir()) == [f'{directory.name}.mcap',
                                                           'metadata.yaml']
    metadata = yaml.safe_load((directory / 'metadata.yaml').read_text())
    information = metadata['rosbag2_bagfile_information']
    assert information['message_count'] == messages
    assert sum(topic['message_count']
               for topic in information['topics_with_message_count']) == messages
    with Reader(directory) as reader:
        assert reader.message_count == messages
        assert sum(1 for _ in reader.messages()) == messages
    decoded = read_messages(directory)
    assert len(decoded) == messages
    return decoded


def run_scenario_with_bag(duration: float, out: Path, bag: Path) -> subprocess.CompletedProcess:
    """Run the real run_scenario with ``--bag`` as a user would; return what it did."""
    return subprocess.run(
        [str(BIN / 'run_scenario'), '--duration', f'{duration:g}', '--output-dir', str(out),
         '--quiet', '--no-plot', '--bag', str(bag)],
        capture_output=True, text=True, timeout=240)


def test_run_scenario_refuses_a_bag_on_a_read_only_filesystem(tmp_path):
    with tmpfs(tmp_path / 'ro', 'ro,size=64k') as read_only:
        out = tmp_path / 'out'
        done = run_scenario_with_bag(0.5, out, read_only / 'bag')
        assert done.returncode == 2, done.stderr
        line = one_error_line(done.stderr, f'run_scenario: error: --bag {read_only / "bag"}: ')
        assert 'Read-only file system' in line
        assert done.stdout == ''
        assert list(read_only.iterdir()) == []
    assert [path.name for path in out.glob('*') if path.name.startswith('results')
            or path.name.startswith('summary')] == []


@pytest.mark.slow
def test_run_scenario_on_a_disk_that_fills_under_its_bag_stops_in_one_line(tmp_path):
    with tmpfs(tmp_path / 'small', 'size=1m') as small:
        out = tmp_path / 'out'
        done = run_scenario_with_bag(60.0, out, small / 'bag')
        assert done.returncode == 3, done.stderr
        # the nodes log their lifecycle at INFO; nothing else may come but the one line
        errors = [line for line in done.stderr.splitlines() if not line.startswith('[INFO]')]
        assert 'Traceback' not in done.stderr and 'FATAL' not in done.stderr, done.stderr
        line = one_error_line('\n'.join(errors), f'run_scenario: error: --bag {small / "bag"}: ')
        assert 'No space left on device' in line and 'no results written' in line
        held = int(line.split('holds the ')[1].split(' messages')[0])
        assert held > 0
        check_readable_bag(small / 'bag', held)
    assert [path.name for path in out.glob('*') if path.name.startswith('results')
            or path.name.startswith('summary')] == []


def test_record_refuses_a_read_only_directory_naming_its_own_argument(tmp_path):
    with tmpfs(tmp_path / 'ro', 'ro,size=64k') as read_only:
        done = subprocess.run([str(BIN / 'record'), str(read_only / 'bag')],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, done.stderr
        line = one_error_line(done.stderr, f'record: error: bag directory {read_only / "bag"}: ')
        assert 'Read-only file system' in line and '--bag' not in line
        assert list(read_only.iterdir()) == []


def test_record_refuses_a_full_disk_before_recording(tmp_path):
    with tmpfs(tmp_path / 'disk', 'size=1m') as disk:
        fill(disk)
        done = subprocess.run([str(BIN / 'record'), str(disk / 'bag')],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, done.stderr
        line = one_error_line(done.stderr, f'record: error: bag directory {disk / "bag"}: ')
        assert 'No space left on device' in line and '--bag' not in line
        assert [path.name for path in disk.iterdir()] == ['filler']


def test_check_bag_directory_proves_the_parent_writable(tmp_path):
    with tmpfs(tmp_path / 'ro', 'ro,size=64k') as read_only:
        with pytest.raises(BagError, match=r'^--bag .*: cannot create it: Read-only file '
                                           r'system$'):
            check_bag_directory(read_only / 'bag')
        with pytest.raises(BagError, match=r'^bag directory .*Read-only file system'):
            check_bag_directory(read_only / 'bag', label='bag directory')
    check_bag_directory(tmp_path / 'bag')
    assert list(tmp_path.iterdir()) == [tmp_path / 'ro']  # the probe left nothing


def test_a_disk_that_fills_keeps_a_closed_bag_of_what_was_written(tmp_path):
    with tmpfs(tmp_path / 'disk', 'size=1m') as disk:
        bag = BagRecorder(disk / 'bag', label='bag directory')
        with pytest.raises(BagWriteError) as caught:
            for k in range(10**6):  # the disk holds far fewer
                bag.write('/x', Float64(data=float(k)), k)
        message = str(caught.value)
        assert message.startswith(f'bag directory {disk / "bag"}: No space left on device')
        assert '\n' not in message and '--bag' not in message
        written = bag.messages
        assert 0 < written < k
        assert f'the {written} messages' in message
        bag.close()  # already closed by the failure: nothing more to do
        with pytest.raises(BagWriteError):
            bag.write('/x', Float64(data=0.0), 0)
        decoded = check_readable_bag(disk / 'bag', written)
        assert [(stamp, float(value.data)) for stamp, value in decoded] == [
            (k, float(k)) for k in range(written)]


def test_a_disk_full_at_close_keeps_what_was_written_before(tmp_path):
    with tmpfs(tmp_path / 'disk', 'size=1m') as disk:
        bag = BagRecorder(disk / 'bag')
        sent = 10_000  # more than one chunk: some written out, the rest still in memory
        for k in range(sent):
            bag.write('/x', Float64(data=float(k)), k)
        fill(disk)
        with pytest.raises(BagWriteError, match=r'^--bag .*: No space left on device'):
            bag.close()
        written = bag.messages
        assert 0 < written < sent
        (disk / 'filler').unlink()
        decoded = check_readable_bag(disk / 'bag', written)
        assert [stamp for stamp, _ in decoded] == list(range(written))


class Diagnostics(Node):
    """Publishes large diagnostics, to fill a disk quickly through a recorder."""

    def __init__(self, context) -> None:
        super().__init__('disk_filler', context=context)
        self.publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 100)
        self.message = DiagnosticArray(status=[DiagnosticStatus(
            name='filler', values=[KeyValue(key='payload', value='x' * 16384)])])


def test_record_on_a_disk_that_fills_stops_with_a_readable_bag(ros, tmp_path, processes):
    with tmpfs(tmp_path / 'disk', 'size=1m') as disk:
        recorder = subprocess.Popen([str(BIN / 'record'), str(disk / 'bag')],
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    text=True)
        processes.append(recorder)
        node = ros.node(Diagnostics(ros.context))
        executor = ros.executor(node)
        spin_until(executor, lambda: node.publisher.get_subscription_count() >= 1,
                   timeout=60.0, what='record to subscribe to /diagnostics')
        # bounded: record must stop by itself once the disk is full (the spins pace the
        # publisher, so that record keeps up: what it misses does not matter)
        deadline = time.monotonic() + 120.0
        published = 0
        while recorder.poll() is None:
            assert time.monotonic() < deadline, f'record did not stop ({published} sent)'
            node.publisher.publish(node.message)
            published += 1
            executor.spin_once(timeout_sec=0.01)
        output = recorder.stdout.read()
        assert recorder.wait() == 3, output
        lines = output.splitlines()
        assert lines[0] == 'record: recording /diagnostics', output
        line = one_error_line('\n'.join(lines[1:]),
                              f'record: error: bag directory {disk / "bag"}: No space left '
                              'on device')
        assert '--bag' not in line
        decoded = read_messages(disk / 'bag')
        assert f'the {len(decoded)} messages' in line
        check_readable_bag(disk / 'bag', len(decoded))
        assert decoded and all(message.status[0].values[0].value == 'x' * 16384
                               for _, message in decoded)
        assert os.path.getsize(disk / 'bag' / 'bag.mcap') > 16384 * len(decoded)
