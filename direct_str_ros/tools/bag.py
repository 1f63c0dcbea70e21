"""
Runs recorded as rosbag2: a directory with metadata.yaml and one MCAP file.

Written with the maintained ``rosbags`` library (no bag writer of our own), from messages
serialized by rclpy itself, so ``ros2 bag info``, Foxglove and PlotJuggler open the result.
Every message is stamped with its simulated (or node) time.

A bag stays readable when its disk fills (or any write fails): messages go to the file in
chunks of :data:`CHUNK_BYTES`, and room to close the bag (the MCAP summary and
metadata.yaml) is held in a reserve file beside it. On the first failed write the chunk being
written is dropped, the reserve is given back, and the bag is closed with the messages of the
chunks written before; :class:`BagWriteError` then says how many those are.
"""

from collections import defaultdict
from dataclasses import dataclass
import errno
from io import BytesIO
import os
from pathlib import Path
from typing import Any, Optional

from rclpy.serialization import serialize_message

#: Bytes of messages held in memory before they are written out as one MCAP chunk: what a
#: full disk (or a crash) can lose at most.
CHUNK_BYTES = 256 * 1024
#: The reserve kept free to close a bag: a base, per topic, per chunk (and per message
#: definition, added as they come), bytes.
RESERVE_BASE = 16 * 1024
RESERVE_PER_TOPIC = 2 * 1024
RESERVE_PER_CHUNK = 128
#: The reserve file in the bag directory while the bag is open (removed when it is closed).
RESERVE_NAME = '.reserved_space'


class BagError(ValueError):
    """A bag cannot be written where asked."""


class BagWriteError(RuntimeError):
    """Writing a bag failed (a full disk, say); the message says what the bag still holds."""


def _allocate(descriptor: int, size: int) -> None:
    """Allocate ``size`` bytes of real space for a file (raise OSError where there is none)."""
    try:
        os.posix_fallocate(descriptor, 0, size)
    except OSError as error:
        if error.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
            raise
        os.lseek(descriptor, 0, os.SEEK_SET)  # no fallocate on this filesystem: write zeros
        block = bytes(4096)
        for start in range(0, size, len(block)):
            os.write(descriptor, block[:size - start])


def check_bag_directory(directory: Path, label: str = '--bag') -> None:
    """
    Check, before a run, that a bag can be written to ``directory``.

    The check is real: the directory is created, room for a first chunk and the reserve is
    allocated in it, and both are removed again.

    :param directory: the bag directory; it must not exist yet (rosbag2 creates it)
    :param label: what the messages call the directory (the option or argument naming it)
    :raises BagError: naming the problem
    """
    directory = Path(directory)
    if directory.exists() or directory.is_symlink():
        raise BagError(f'{label} {directory}: already exists; a bag goes into a new directory')
    if not directory.parent.is_dir():
        raise BagError(f'{label} {directory}: its parent directory does not exist')
    try:
        directory.mkdir()
    except FileExistsError:
        raise BagError(f'{label} {directory}: already exists; a bag goes into a new '
                       'directory') from None
    except OSError as error:
        raise BagError(f'{label} {directory}: cannot create it: {error.strerror}') from None
    probe = directory / RESERVE_NAME
    try:
        descriptor = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            _allocate(descriptor, CHUNK_BYTES + RESERVE_BASE)
        finally:
            os.close(descriptor)
    except OSError as error:
        needs = (f' (a bag needs {(CHUNK_BYTES + RESERVE_BASE) // 1024} KiB free to start)'
                 if error.errno == errno.ENOSPC else '')
        raise BagError(f'{label} {directory}: cannot write there: {error.strerror}'
                       f'{needs}') from None
    finally:
        probe.unlink(missing_ok=True)
        directory.rmdir()


@dataclass
class _Written:
    """The state of the bag as of its last chunk written out (what a failure keeps)."""

    offset: int
    messages: int
    counts: dict[int, int]
    channel_stats: dict[int, int]
    timestamps: tuple[int, int, int, int]
    chunks: int


class BagRecorder:
    """
    Writes messages of any ROS 2 type into a new rosbag2 directory (MCAP storage).

    :param directory: the bag directory (created; must not exist)
    :param label: what error messages call the directory (the option or argument naming it)
    :raises BagError: if the bag cannot be started there
    """

    def __init__(self, directory: Path, label: str = '--bag') -> None:
        check_bag_directory(directory, label)
        self.directory = Path(directory)
        self.label = label
        self.messages = 0
        # rosbags is imported by a recorder, not with the module: the commands that can
        # record (run_scenario, record) then start 0.05 s sooner when they do not
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import get_typestore, Stores

        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.directory, version=9, storage_plugin=StoragePlugin.MCAP)
        self._connections: dict[str, Any] = {}
        self._failure: Optional[BagWriteError] = None
        self._reserve: Optional[int] = None
        self._reserved = 0
        try:
            self._writer.open()
            self._mcap = self._writer.storage.path
            self._reserve = os.open(self.directory / RESERVE_NAME,
                                    os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            self._written = self._flush()
        except OSError as error:
            self._release_reserve()
            if self._writer.storage is not None:
                try:
                    self._writer.storage.bio.close()
                except OSError:
                    pass
            if self.directory.is_dir():
                for path in self.directory.iterdir():
                    path.unlink()
                self.directory.rmdir()
            raise BagError(f'{label} {directory}: cannot write there: '
                           f'{error.strerror}') from None

    def write(self, topic: str, message: Any, stamp_ns: int) -> None:
        """
        Record one rclpy message.

        :param topic: the absolute topic name
        :param message: the message (any rclpy message type)
        :param stamp_ns: its time, nanoseconds
        :raises BagWriteError: if the bag could not be written (it is closed then, with the
            messages written before)
        """
        if self._failure is not None:
            raise self._failure
        try:
            connection = self._connections.get(topic)
            if connection is None:
                kind = type(message)
                msgtype = f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"
                connection = self._connections[topic] = self._writer.add_connection(
                    topic, msgtype, typestore=self._typestore)
                self._reserve_space()
            self._writer.write(connection, stamp_ns, serialize_message(message))
            self.messages += 1
            storage = self._writer.storage
            if len(storage.chunks) > self._written.chunks or \
                    storage.chunk.bio.tell() >= CHUNK_BYTES:
                self._written = self._flush()
        except OSError as error:
            self._fail(error)

    def close(self) -> None:
        """
        Finish the bag (writes metadata.yaml); nothing to do after a :class:`BagWriteError`.

        :raises BagWriteError: if the last messages could not be written (the bag is closed
            with those written before)
        """
        if self._failure is not None or self._writer.storage is None:
            return
        try:
            self._written = self._flush()
            self._release_reserve()
            self._writer.close()
        except OSError as error:
            self._fail(error)

    def _flush(self) -> _Written:
        """Write the pending chunk out; return the state that a later failure keeps."""
        writer, storage = self._writer, self._writer.storage
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        self._reserve_space()
        return _Written(storage.bio.tell(), self.messages, dict(writer.counts),
                        dict(storage.channel_stats),
                        (writer.min_timestamp, writer.max_timestamp,
                         storage.message_start_time, storage.message_end_time),
                        len(storage.chunks))

    def _reserve_space(self) -> None:
        """Grow the reserve to what closing the bag as it is now would need."""
        connections = self._writer.connections
        definitions = {c.msgtype: len(c.msgdef.data) for c in connections}
        needed = (RESERVE_BASE + RESERVE_PER_TOPIC * len(connections)
                  + sum(definitions.values())
                  + (RESERVE_PER_CHUNK + 16 * len(connections))
                  * (len(self._writer.storage.chunks) + 1))
        if needed > self._reserved:
            needed += RESERVE_BASE  # grow in steps, not for every chunk
            _allocate(self._reserve, needed)
            self._reserved = needed

    def _release_reserve(self) -> None:
        """Give the reserved space back, for the summary and metadata.yaml."""
        if self._reserve is not None:
            os.close(self._reserve)
            self._reserve = None
            (self.directory / RESERVE_NAME).unlink(missing_ok=True)

    def _fail(self, error: OSError) -> None:
        """
        Close the bag with the chunks written before ``error``; raise what it holds.

        :raises BagWriteError: always
        """
        written, writer = self._written, self._writer
        storage = writer.storage
        if storage is not None:
            try:
                storage.bio.close()  # what it still held goes, or not: truncated below
            except OSError:
                pass
        self._truncate(written.offset)
        self._release_reserve()
        closed = False
        if storage is not None:
            writer.counts = {key: written.counts.get(key, 0) for key in writer.counts}
            storage.channel_stats = {key: written.channel_stats.get(key, 0)
                                     for key in storage.channel_stats}
            (writer.min_timestamp, writer.max_timestamp, storage.message_start_time,
             storage.message_end_time) = written.timestamps
            del storage.chunks[written.chunks:]
            from rosbags.rosbag2.storage_mcap import PendingChunk

            storage.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
            try:
                storage.bio = open(self._mcap, 'ab')
                writer.close()
                closed = True
            except OSError:
                try:
                    storage.bio.close()
                except OSError:
                    pass
                writer.storage = None
        if not closed:
            self._truncate(written.offset)
            writer.metapath.with_suffix('.yaml.tmp').unlink(missing_ok=True)
        self.messages = written.messages
        what = (f'the bag holds the {written.messages} messages written before it (closed, '
                'with metadata.yaml)' if closed else
                f'the bag could not be closed: its MCAP file holds the {written.messages} '
                'messages written before it, without an index or metadata.yaml')
        reason = error.strerror or str(error)
        self._failure = BagWriteError(f'{self.label} {self.directory}: {reason} while '
                                      f'writing; {what}')
        raise self._failure from None

    def _truncate(self, size: int) -> None:
        """Cut the MCAP file back to ``size`` bytes, if it can be."""
        try:
            os.truncate(self._mcap, size)
        except OSError:
            pass
