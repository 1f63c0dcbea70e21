"""
The executors the package spins its nodes with, the one way it spins them, and ``main()``.

``events`` (rclpy.experimental.EventsExecutor, the default) dispatches callbacks from C++,
which is much faster than ``single`` (SingleThreadedExecutor; docs/benchmark.md has the
numbers); its lockstep runs are bit-identical to the offline loop (tested). Two of its quirks
(rclpy 7.1) shape how it is spun: ``spin()`` does not return on Ctrl-C, and
``spin_until_future_complete`` honours its timeout only when idle. So nothing here calls
``spin()``: :func:`spin` runs the executor from the main thread until a progress future the
nodes complete every so often (or an idle timeout), checking the context and the caller's
condition in between, and Ctrl-C ends every executable cleanly with either executor (tested).
"""

import argparse
import contextlib
import faulthandler
import gc
import io
from pathlib import Path
import signal
import sys
from typing import Any, Callable, Optional, Sequence

from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes.parameters import command_line_parameters, warn_overridden
import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import install_signal_handlers, SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

RCLError = _rclpy.RCLError

#: Seconds an executable's clean-up after its spin may take before the process ends itself
#: (killed by SIGALRM, after every thread's Python stack is printed on standard error):
#: rclpy's teardown can deadlock inside Fast DDS 2.14 (the participant's
#: ``set_listener(nullptr)`` against a discovery callback of a participant leaving at the same
#: moment; 1 in 40 simultaneous Ctrl-C of a loop's four processes here), holding the GIL, so
#: nothing in Python could end it. A clean-up takes well under a second.
TEARDOWN_TIMEOUT = 10.0

#: Executor names accepted by ``--executor``.
EXECUTORS = ('events', 'single')
DEFAULT_EXECUTOR = 'events'


def has_file_descriptor(stream: Any) -> bool:
    """
    Return True if ``stream`` writes to a file descriptor (not a captured or absent stream).

    :param stream: a stream such as ``sys.stderr`` (None in a process without one)
    :return: whether faulthandler can write to it
    """
    try:
        stream.fileno()
    except (AttributeError, OSError, io.UnsupportedOperation):
        return False
    return True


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
        if not has_file_descriptor(stderr):
            sys.stderr = sys.__stderr__
        try:
            return EventsExecutor(context=context)
        finally:
            sys.stderr = stderr
    if name == 'single':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'unknown executor {name!r}: must be one of {list(EXECUTORS)}')


@contextlib.contextmanager
def frozen_startup():
    """
    Keep every object made so far out of the garbage collector's reach while the nodes spin.

    A full collection walks every object the interpreter tracks, and after rclpy, numpy and
    scipy are imported and the nodes made that is hundreds of thousands: 13 to 17 ms here
    once every few seconds on wall-clock time, a dozen ticks missed at 1 kHz. The modules,
    nodes and their buffers live until the process ends anyway; frozen (``gc.freeze``),
    collections walk only what the ticks made since, a fraction of a millisecond. On leaving
    the block they are unfrozen: a cycle of frozen objects is never collected, so a caller
    that makes nodes again and again (the benchmark's loops, tests in one process) would
    otherwise keep every node it dropped, its buffers and its DDS participant.
    """
    gc.collect()  # (what start-up left over is freed, not frozen)
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def spin(executor: Executor, context: Context, progress: Callable[[], Future],
         until: Optional[Callable[[], bool]] = None,
         between: Optional[Callable[[], None]] = None) -> bool:
    """
    Spin from the calling (main) thread until ``until()`` holds or the context shuts down.

    The executor runs uninterrupted until the future ``progress()`` returns completes (or
    0.5 s pass idle): EventsExecutor then dispatches every callback from C++, instead of
    returning to Python after each one as ``spin_once`` does.

    :param executor: the executor holding the nodes
    :param context: its context (Ctrl-C shuts it down)
    :param progress: returns a future completed after a while of the nodes' progress
    :param until: the stop condition (None: until shutdown)
    :param between: called each time the executor returns (progress reports, stall checks);
        what it raises ends the spin
    :return: True if ``until()`` held, False if the context was shut down
    """
    while context.ok():
        if until is not None and until():
            return True
        try:
            executor.spin_until_future_complete(progress(), timeout_sec=0.5)
        except Exception:
            if context.ok():
                raise
            return False  # shut down (Ctrl-C) under a running callback: that is the way out
        if between is not None:
            between()
    return False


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


def subscribed(count: Callable[[], int], context: Context, own: int = 0) -> bool:
    """
    Return True if a subscription matches a publisher; False once the context is shut down.

    As for :func:`publish`: the count fails under a callback the moment Ctrl-C shuts the
    context down, and a sample then has no reader anyway.

    :param count: the publisher's count of matching subscriptions: its handle's
        (``publisher.handle.get_subscription_count``, rclpy's method less the handle's use
        count around it: 0.3 us a call instead of 1.4 us, measured; a destroyed publisher's
        raises RCLError)
    :param context: the publisher's context
    :param own: how many of the matching subscriptions not to count (the caller's own)
    :return: whether a subscription (other than those) matches
    """
    try:
        return count() > own
    except RCLError:
        if context.ok():
            raise
        return False


def quiet_interrupts() -> None:
    """
    Let Ctrl-C only shut rclpy down, without also raising KeyboardInterrupt in a callback.

    rclpy's SIGINT handler (installed by ``rclpy.init`` on the default context, or with
    ``SignalHandlerOptions.ALL``) shuts the contexts down and then calls the handler that was
    installed before it; Python's default one raises KeyboardInterrupt inside whatever
    callback is running, which EventsExecutor reports as a traceback. Call this before
    ``rclpy.init``; the spin loops then end because the context is no longer ok.
    """
    del _interrupts[:]
    signal.signal(signal.SIGINT, _note_interrupt)


#: The SIGINTs the Python handler saw (it acts alone until rclpy's handlers are installed;
#: a SIGTERM in that moment takes its default action).
_interrupts: list[int] = []


def _note_interrupt(signum: int, frame: Any) -> None:
    """Note a SIGINT: :func:`run_node` acts on one that came during its start."""
    _interrupts.append(signum)


def handle_interrupts(executor: Executor, context: Context) -> None:
    """
    Install rclpy's SIGINT/SIGTERM handlers once ``executor`` holds its nodes' entities.

    rclpy's handlers shut the context down from a thread of their own, at any moment.
    EventsExecutor (rclpy 7.1) takes a node's entities (``add_node``, then its first spin)
    in steps that need a valid context; shut down between two of them, it keeps callbacks it
    no longer tracks and aborts the process when it is destroyed ("Destroying callback
    manager with callbacks remaining"; CI's SIGABRT, reproduced 10 times in 240 starts under
    load, never with this). So ``rclpy.init`` runs without them (``SignalHandlerOptions.NO``
    after :func:`quiet_interrupts`), the nodes are added, and this takes their entities with
    a zero-timeout spin and then installs the handlers; a Ctrl-C noted before that shuts
    the context down now, and the spin loop ends at once.

    :param executor: the executor, its nodes added
    :param context: their context
    """
    executor.spin_once(timeout_sec=0.0)  # runs what add_node queued: takes the entities
    install_signal_handlers(SignalHandlerOptions.ALL)
    if _interrupts:
        context.try_shutdown()


@contextlib.contextmanager
def teardown_watchdog(timeout: Optional[float] = None):
    """
    Kill the process (SIGALRM) if the block outlasts a bound, every thread's stack printed.

    For an executable's clean-up only (:func:`serve_nodes`, in the main thread): it ends the
    whole process, and it takes the one faulthandler timer a process has. Neither needs the
    GIL: faulthandler's thread prints the stacks at the bound, the kernel delivers SIGALRM
    (its default action, termination) half a second later; so it ends a hang in native code
    that holds it, with an exit status of its own (-14, 142 in a shell) that no outcome of
    a run has. Without a standard error that is a file, nothing is printed.

    :param timeout: the bound, seconds (None: :data:`TEARDOWN_TIMEOUT`)
    """
    bound = TEARDOWN_TIMEOUT if timeout is None else timeout
    stream = sys.__stderr__ if has_file_descriptor(sys.__stderr__) else None
    if stream is not None:
        faulthandler.dump_traceback_later(bound, file=stream)
    previous = signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, bound + 0.5)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if stream is not None:
            faulthandler.cancel_dump_traceback_later()


def close_all(context: Context, executor: Optional[Executor] = None,
              nodes: Sequence[Node] = ()) -> None:
    """
    Release what a run made, whatever happened: the executor, the nodes, then the context.

    :param context: the run's context (shut down last, if it is not already)
    :param executor: its executor, None if it was not created
    :param nodes: the nodes created so far
    """
    if executor is not None:
        executor.shutdown()
    for node in nodes:
        node.destroy_node()
    context.try_shutdown()


def serve_nodes(context: Context, executor_name: str, build: Callable[[dict], Node],
                until: Optional[Callable[[Any], bool]] = None,
                outcome: Optional[Callable[[Any], int]] = None,
                errors: tuple[type, ...] = ()) -> int:
    """
    Build nodes on ``context``, spin them until done, stop on Ctrl-C or shutdown, clean up.

    The one way an executable spins its nodes (:func:`run_process`: :func:`run_node` one
    node, ``loop`` a loop of four). ``rclpy.init`` has run with ``SignalHandlerOptions.NO`` after
    :func:`quiet_interrupts` (see :func:`handle_interrupts`). What start-up made is frozen
    while it spins (:func:`frozen_startup`). The clean-up is bounded
    (:func:`teardown_watchdog`): a Ctrl-C never leaves the process hanging.

    :param context: the initialized context
    :param executor_name: one of :data:`EXECUTORS`
    :param build: makes the nodes, putting each in the dict it is given as soon as it exists
        (a failure halfway closes those made), and returns the node whose
        ``progress_future`` paces the spin (:func:`spin`)
    :param until: stop spinning once this returns True for that node (None: until shutdown)
    :param outcome: the exit code for that node once it stopped (None: 0)
    :param errors: exceptions that always propagate (after the clean-up), even during a
        Ctrl-C; any other exception propagates only if the context is still up (Ctrl-C while
        the nodes were being built makes whatever they were creating fail: an interruption,
        not an error)
    :return: 0, or ``outcome``; 0 if interrupted
    """
    nodes: dict[str, Node] = {}
    executor = None
    code = 0
    try:
        node = build(nodes)
        executor = create_executor(executor_name, context)
        for each in nodes.values():
            executor.add_node(each)
        with frozen_startup():  # (before rclpy's handlers: a Ctrl-C in it is noted, as before)
            handle_interrupts(executor, context)
            spin(executor, context, node.progress_future,
                 None if until is None else lambda: until(node))
        code = 0 if outcome is None else outcome(node)
    except errors:
        raise
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: B902 (only to tell Ctrl-C during the start from a failure)
        if context.ok():
            raise
    finally:
        with teardown_watchdog():
            close_all(context, executor, list(nodes.values()))
    return code


def ros_arguments_problem(error: Exception) -> str:
    """
    Return what rcl found wrong in a command line's ROS arguments, in one line.

    :param error: what ``rclpy.init`` raised (rcl's message ends with the C sources' lines)
    :return: the problem, e.g. ``Couldn't parse params file: '--params-file x.yaml'. Error:
        Error opening YAML file``
    """
    if isinstance(error, _rclpy.UnknownROSArgsError):
        return f'unknown ROS arguments {error}'
    text = ' '.join(str(error).split())
    for prefix in ('failed to initialize rcl: ', 'Failed to parse ROS arguments: '):
        text = text.removeprefix(prefix)
    return text.split(', at /')[0].rstrip()


def run_node(node_class: Callable[..., Node], args: Optional[list[str]] = None,
             until: Optional[Callable[[Any], bool]] = None,
             outcome: Optional[Callable[[Any], int]] = None) -> int:
    """
    Run one node the Jazzy way: init, spin, stop on Ctrl-C or shutdown, clean up.

    Besides ``--ros-args ...`` the command line takes ``--executor {events,single}``. The
    node class provides ``progress_future()`` (see :func:`spin`).

    :param node_class: builds the node (called after ``rclpy.init`` with ``context=``)
    :param args: command-line arguments (``sys.argv`` when None), ``--ros-args`` included
    :param until: stop spinning once this returns True for the node (None: spin forever)
    :param outcome: the exit code for the node once it stopped (None: 0)
    :return: the process exit code: 0 (or ``outcome``), 2 for an invalid parameter or option
    """
    def build(context: Context, nodes: dict) -> Node:
        node = nodes['node'] = node_class(context=context)
        return node
    return run_process(build, 'Run the node; ROS arguments follow --ros-args.', args, until,
                       outcome)


def run_process(build: Callable[[Context, dict], Node], description: str,
                args: Optional[list[str]] = None,
                until: Optional[Callable[[Any], bool]] = None,
                outcome: Optional[Callable[[Any], int]] = None) -> int:
    """
    Run the nodes of one process the Jazzy way: init, spin, stop on Ctrl-C, clean up.

    The one ``main()`` of every executable (:func:`run_node` for one node). Besides
    ``--ros-args ...`` the command line takes ``--executor {events,single}``; a ``-p`` of
    the command line that a later ``--params-file`` overrides is warned about, for each node.

    :param build: makes the nodes on the initialized context, putting each in the dict it
        is given as soon as it exists, and returns the one whose ``progress_future`` paces
        the spin (:func:`serve_nodes`)
    :param description: what the executable does, for ``--help``
    :param args: command-line arguments (``sys.argv`` when None), ``--ros-args`` included
    :param until: stop spinning once this returns True for the pacing node (None: forever)
    :param outcome: the exit code for that node once it stopped (None: 0)
    :return: the process exit code: 0 (or ``outcome``), 2 for an invalid parameter or option
    """
    argv = sys.argv if args is None else ['node', *args]
    parser = argparse.ArgumentParser(prog=Path(argv[0]).name, description=description)
    parser.add_argument('--executor', choices=EXECUTORS, default=DEFAULT_EXECUTOR,
                        help=f'rclpy executor (default: {DEFAULT_EXECUTOR})')
    try:  # rcl parses the ROS arguments (and reads --params-file) in both
        options = parser.parse_args(remove_ros_args(argv)[1:])
        # rclpy's signal handlers go in once the executor holds the node (handle_interrupts)
        quiet_interrupts()
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except (_rclpy.RCLError, _rclpy.UnknownROSArgsError) as error:
        print(f'{parser.prog}: error: {ros_arguments_problem(error)}', file=sys.stderr)
        return 2
    context = rclpy.get_default_context()

    def build_and_warn(nodes: dict) -> Node:
        node = build(context, nodes)
        for each in nodes.values():
            warn_overridden(each, command_line_parameters(argv[1:], each.get_name()))
        return node
    refused = (ParameterError, ParameterException)
    try:
        return serve_nodes(context, options.executor, build_and_warn, until, outcome, refused)
    except refused as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
