"""
Runs recorded as rosbag2: a directory with metadata.yaml and one MCAP file.

Written with the maintained ``rosbags`` library (no bag writer of our own), from messages
serialized by rclpy itself, so ``ros2 bag info``, Foxglove and PlotJuggler open the result.
Every message is stamped with its simulated (or node) time.
"""

from pathlib import Path
from typing import Any

from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores


class BagError(ValueError):
    """A bag cannot be written where asked."""


def check_bag_directory(directory: Path) -> None:
    """
    Check, before a run, that a bag can be written to ``directory``.

    :param directory: the bag directory; it must not exist yet (rosbag2 creates it)
    :raises BagError: naming the problem
    """
    directory = Path(directory)
    if directory.exists():
        raise BagError(f'--bag {directory}: already exists; a bag goes into a new directory')
    if not directory.parent.is_dir():
        raise BagError(f'--bag {directory}: its parent directory does not exist')


class BagRecorder:
    """
    Writes messages of any ROS 2 type into a new rosbag2 directory (MCAP storage).

    :param directory: the bag directory (created; must not exist)
    """

    def __init__(self, directory: Path) -> None:
        check_bag_directory(directory)
        self.directory = Path(directory)
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.directory, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._connections: dict[str, Any] = {}
        self.messages = 0

    def write(self, topic: str, message: Any, stamp_ns: int) -> None:
        """
        Record one rclpy message.

        :param topic: the absolute topic name
        :param message: the message (any rclpy message type)
        :param stamp_ns: its time, nanoseconds
        """
        connection = self._connections.get(topic)
        if connection is None:
            kind = type(message)
            msgtype = f"{kind.__module__.split('.')[0]}/msg/{kind.__name__}"
            connection = self._connections[topic] = self._writer.add_connection(
                topic, msgtype, typestore=self._typestore)
        self._writer.write(connection, stamp_ns, serialize_message(message))
        self.messages += 1

    def close(self) -> None:
        """Finish the bag (writes metadata.yaml)."""
        self._writer.close()
