"""
``loop``: one loop's four nodes in one process, handing one another their samples by calls.

What ``ros2 run`` of the four executables runs in four processes, in one: the reference
generator, the reference model, the plant and the controller, with their usual names (a
``__ns:=`` remap puts the loop in a namespace), parameters (``-p`` and ``--params-file`` as
for each node; a ``-p name:=value`` without a node's name goes to every node that has the
parameter), topics, services and ``/diagnostics``. Each input whose publisher is in the
loop is given its samples by a call from it
(:func:`~direct_str_ros.nodes.in_process.compose_in_process`): no serialization, no DDS and
no executor between the nodes, so the loop takes a fraction of the CPU of four processes
and the controller gets the plant's sample within the plant's tick; the nodes due at the same
instants (on wall-clock time all four with the default ``tick_offset``, or the generator, the
model and the plant with the controller phased after them) tick in turn from one timer
(:func:`~direct_str_ros.nodes.shared_timers.share_timers`). The topics stay visible: a
subscription from outside (``ros2 topic echo``, a bag, a lockstep clock) gets every sample
from when it matches. A ``trigger: input`` controller takes its plant samples over DDS (its
tick then runs in the executor, not inside the plant's), and a managed controller
(``autostart: false``) subscribes to its inputs once configured. Several loops: one
``loop`` process per loop, each in its namespace, or ``run_scenario`` on simulated time.
"""

import sys
from typing import Any, Optional

from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.executors import run_process
from direct_str_ros.nodes.in_process import compose_in_process
from direct_str_ros.tools.scenario import NODES
from rclpy.context import Context


def build_loop(context: Context, nodes: dict) -> Any:
    """
    Make the loop's four nodes on ``context``, wire their samples by calls, share timers.

    :param context: the initialized context (its command line names the namespace and the
        parameters)
    :param nodes: filled with the nodes as they are made, by name
    :return: the controller, which paces the spin
    :raises ParameterError: if a node's name remap gave two nodes one name
    """
    for name, node_class in NODES.items():
        nodes[name] = node_class(context=context)
    names = [node.get_fully_qualified_name() for node in nodes.values()]
    shared = sorted({name for name in names if names.count(name) > 1})
    if shared:
        raise ParameterError('__node', shared[0], "a loop's four nodes need their own names; "
                             'remap one node with <node>:__node:=<name>, not all of them')
    compose_in_process(list(nodes.values()))
    return nodes['controller']


def main(args: Optional[list[str]] = None) -> int:
    """
    Run one loop's four nodes in this process until Ctrl-C.

    :param args: command-line arguments (``sys.argv`` when None), ``--ros-args`` included
    :return: the exit code: 0, or 2 for an invalid parameter, option or ROS argument
    """
    return run_process(build_loop, "Run a loop's four nodes in one process, their samples "
                       'handed over by calls; ROS arguments follow --ros-args.', args)


if __name__ == '__main__':
    sys.exit(main())
