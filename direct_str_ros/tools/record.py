"""
``record``: a wall-clock run recorded as a rosbag2 (MCAP) until Ctrl-C.

Subscribes to every data topic of the loop (relative names, so ``--ros-args -r
__ns:=/robot1`` records that loop), ``/diagnostics`` and ``/clock``, and writes each message
stamped with its arrival time on the node clock (simulated time with ``use_sim_time``). The
first message on each topic is announced (``record: recording /robot1/reference``)::

    record /tmp/run_bag --ros-args -r __ns:=/robot1

Data topics are subscribed best effort and volatile, so every publisher matches; a bag of a
wall-clock loop is a record of what arrived, not a lossless log (``run_scenario --bag`` is).

A directory that cannot hold a bag (it exists, its filesystem is read-only or full) is
refused before recording, with exit code 2. If the disk fills while recording (or any write
fails), record stops with exit code 3 and one line saying how many messages the bag holds:
those written out before the failure, in a bag closed with its metadata.yaml.
"""

import argparse
from pathlib import Path
import sys
from typing import Any, Optional

from diagnostic_msgs.msg import DiagnosticArray
from direct_str_ros.nodes.executors import close_all, quiet_interrupts
from direct_str_ros.nodes.qos import WALL_SUBSCRIPTION_QOS
from direct_str_ros.tools.bag import BagError, BagRecorder, BagWriteError, check_bag_directory
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64, Float64MultiArray

#: The loop's data topics, relative to the recorder's namespace.
DATA_TOPICS = ('reference', 'model_output', 'plant_output', 'control',
               'controller/tracking_error', 'controller/gain_y', 'controller/gain_r',
               'controller/excitation', 'controller/saturation',
               'controller/prediction_error')
#: The self-tuner's estimate (one labelled array per tick), relative like the data topics.
ARRAY_TOPICS = ('controller/parameters',)
#: What record's messages call its argument (not run_scenario's ``--bag``).
LABEL = 'bag directory'


class Recorder(Node):
    """
    Writes what arrives on the loop's topics into a bag.

    :param bag: the recorder that writes the bag
    :param kwargs: passed on to :class:`rclpy.node.Node`
    """

    def __init__(self, bag: BagRecorder, **kwargs: Any) -> None:
        super().__init__('record', **kwargs)
        self._bag = bag
        self._heard: set[str] = set()
        for kind, topics in ((Float64, DATA_TOPICS), (Float64MultiArray, ARRAY_TOPICS)):
            for topic in topics:
                self.create_subscription(kind, topic, self._writer(topic),
                                         WALL_SUBSCRIPTION_QOS)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._writer('/diagnostics'),
                                 100)
        self.create_subscription(Clock, '/clock', self._writer('/clock'), 10)

    def _writer(self, topic: str):
        name = self.resolve_topic_name(topic)

        def write(message: Any) -> None:
            self._bag.write(name, message, self.get_clock().now().nanoseconds)
            if name not in self._heard:
                self._heard.add(name)
                print(f'record: recording {name}', file=sys.stderr, flush=True)
        return write


def main(args: Optional[list[str]] = None) -> int:
    """
    Record until Ctrl-C.

    :param args: command-line arguments (``sys.argv[1:]`` when None), ``--ros-args`` included
    :return: the exit code: 0, 2 for a bag directory that cannot be used, 3 if writing the
        bag failed (a full disk: the bag holds what was written before)
    """
    argv = ['record', *(sys.argv[1:] if args is None else args)]
    parser = argparse.ArgumentParser(prog='record', description=__doc__.splitlines()[1])
    parser.add_argument('bag', type=Path, help='the new bag directory')
    options = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        check_bag_directory(options.bag, LABEL)
    except BagError as error:
        print(f'record: error: {error}', file=sys.stderr)
        return 2
    quiet_interrupts()
    rclpy.init(args=argv)
    context = rclpy.get_default_context()
    try:
        bag = BagRecorder(options.bag, LABEL)
    except BagError as error:
        context.try_shutdown()
        print(f'record: error: {error}', file=sys.stderr)
        return 2
    node = executor = None
    failure: Optional[BagWriteError] = None
    try:
        node = Recorder(bag, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        while context.ok():
            try:
                executor.spin_once(timeout_sec=0.2)
            except BagWriteError as error:
                failure = error  # the bag is closed with what was written before
                break
            except Exception:  # noqa: B902 (only to tell Ctrl-C from a failure)
                if context.ok():
                    raise
                break  # Ctrl-C shut the context down under spin_once: the way out
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        close_all(context, executor, [node] if node is not None else [])
        try:
            bag.close()
        except BagWriteError as error:
            failure = error
    if failure is not None:
        print(f'record: error: {failure}', file=sys.stderr)
        return 3
    print(f'record: wrote {bag.messages} messages to {options.bag}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
