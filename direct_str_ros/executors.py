"""
The executors the package spins its nodes with, and the one way it spins them.

``events`` (rclpy.experimental.EventsExecutor, the default) runs the callbacks from C++; on
this project's benchmark (docs/benchmark.md) the lesson's 40 s study in lockstep takes 6.8 s
of wall time with it against 39.9 s with ``single`` (SingleThreadedExecutor), and a
wall-clock process uses a third of the CPU; its lockstep runs are bit-identical to the
offline loop (tested). Two of its quirks (rclpy 7.1.6) shape how it is spun: ``spin()``
does not return on Ctrl-C (the process hangs at full CPU until killed), and
``spin_until_future_complete`` honours its timeout only when idle. So nothing here calls
``spin()``: :func:`spin` runs it from the main thread until a progress future the nodes
complete every half second (or an idle timeout), checking the context in between, and Ctrl-C
ends every executable cleanly with either executor (tested).
"""

import io
import signal
import sys
from typing import Any, Callable, Optional

from rclpy.context import Context
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.publisher import Publisher
from rclpy.task import Future

RCLError = _rclpy.RCLError

#: Executor names accepted by ``--executor``.
EXECUTORS = ('events', 'single')
DEFAULT_EXECUTOR = 'events'


def create_executor(name: str, context: Context) -> Executor:
    """
    Create an executor by name.

    :param name: one of :data:`EXECUTORS`
    :param context: the rclpy context it serves
    :return: the executor
    """
    if name == 'events':
        # EventsExecutor calls faulthandler.enable(), which needs sys.stderr to have a file
        # descriptor; a captured or redirected stderr (pytest's capsys, a notebook) has none,
        # so lend it the process's own stderr while it is created.
        stderr = sys.stderr
        try:
            stderr.fileno()
        except (AttributeError, OSError, io.UnsupportedOperation):
            sys.stderr = sys.__stderr__
        try:
            return EventsExecutor(context=context)
        finally:
            sys.stderr = stderr
    if name == 'single':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'unknown executor {name!r}: must be one of {list(EXECUTORS)}')


def spin(executor: Executor, context: Context, progress: Callable[[], Future],
         until: Optional[Callable[[], bool]] = None) -> None:
    """
    Spin from the calling (main) thread until the context shuts down or ``until()`` holds.

    The executor runs uninterrupted until the future ``progress()`` returns completes (or
    0.5 s pass idle): EventsExecutor then dispatches every callback from C++, instead of
    returning to Python after each one as ``spin_once`` does.

    :param executor: the executor holding the nodes
    :param context: its context (Ctrl-C shuts it down)
    :param progress: returns a future completed after a while of the nodes' progress
    :param until: an optional stop condition
    """
    while context.ok() and (until is None or not until()):
        try:
            executor.spin_until_future_complete(progress(), timeout_sec=0.5)
        except Exception:
            if context.ok():
                raise
            return  # shut down (Ctrl-C) under a running callback: that is the way out


def publish(publisher: Publisher, message: Any, context: Context) -> None:
    """
    Publish, unless the context has just been shut down (Ctrl-C) under the caller.

    rclpy's signal handler shuts the context down asynchronously, so a callback that is
    publishing at that moment gets an RCLError; that sample has nowhere to go anyway.

    :param publisher: the publisher
    :param message: the message
    :param context: the publisher's context
    """
    try:
        publisher.publish(message)
    except RCLError:
        if context.ok():
            raise


def quiet_interrupts() -> None:
    """
    Let Ctrl-C only shut rclpy down, without also raising KeyboardInterrupt in a callback.

    rclpy's SIGINT handler (installed by ``rclpy.init`` on the default context, or with
    ``SignalHandlerOptions.ALL``) shuts the contexts down and then calls the handler that was
    installed before it; Python's default one raises KeyboardInterrupt inside whatever
    callback is running, which EventsExecutor reports as a traceback. Call this before
    ``rclpy.init``; the spin loops then end because the context is no longer ok.
    """
    signal.signal(signal.SIGINT, lambda signum, frame: None)
