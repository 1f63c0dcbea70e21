"""
Real-time scheduling of a node's process where the system permits it, refused clearly where not.

Three read-only parameters every sampled-data node has, all off by default:

- ``realtime_priority`` (1..98): every thread of the process (the executor's, which runs the
  node's timers and callbacks, and Fast DDS's, which deliver its samples) is scheduled
  ``SCHED_FIFO`` at that priority, and threads started later inherit it, so the rest of the
  machine cannot hold its ticks up (the executor's thread alone would starve the threads it
  waits for; docs/performance.md has the measurement);
- ``cpu`` (>= 0): every thread of the process is pinned to that CPU;
- ``lock_memory``: ``mlockall`` keeps the process's memory resident (no page faults in a tick).

Each needs a privilege (``CAP_SYS_NICE`` or an ``rtprio`` limit, ``CAP_IPC_LOCK`` or a memlock
limit); without it the node refuses to start and says which and why, instead of running
without what was asked for.
"""

import ctypes
import ctypes.util
import errno
import os
from pathlib import Path

#: mlockall flags: current and future pages.
_MCL_CURRENT, _MCL_FUTURE = 1, 2
#: The highest priority a node may take (99 is left to the kernel's own watchdogs).
MAX_PRIORITY = 98


class RealtimeError(RuntimeError):
    """What was asked for is not permitted or not possible; the message says why."""

    def __init__(self, name: str, value: object, reason: str) -> None:
        super().__init__(f"'{name}' = {value!r}: {reason}")
        self.name = name
        self.value = value
        self.reason = reason


def _lock_memory() -> None:
    libc = ctypes.CDLL(ctypes.util.find_library('c'), use_errno=True)
    if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        code = ctypes.get_errno()
        raise RealtimeError('lock_memory', True, f'mlockall failed: {os.strerror(code)} '
                            '(needs CAP_IPC_LOCK, or a memlock limit (ulimit -l) above the '
                            "process's size)")


def _pin(cpu: int) -> None:
    available = os.sched_getaffinity(0)
    if cpu not in available:
        raise RealtimeError('cpu', cpu, f'not one of the CPUs this process may use '
                            f'{sorted(available)}')
    for task in Path('/proc/self/task').iterdir():  # every thread, DDS's included
        try:
            os.sched_setaffinity(int(task.name), {cpu})
        except ProcessLookupError:
            continue  # a thread that ended meanwhile
        except OSError as error:
            raise RealtimeError('cpu', cpu, f'sched_setaffinity failed: {error.strerror}') \
                from None


def _schedule_every_thread(policy: int, priority: int) -> None:
    """Set the scheduling of every thread of the process (later threads inherit it)."""
    for task in [0] + [int(task.name) for task in Path('/proc/self/task').iterdir()]:
        try:
            os.sched_setscheduler(task, policy, os.sched_param(priority))
        except ProcessLookupError:
            continue  # a thread that ended meanwhile


def _prioritize(priority: int) -> None:
    # Every thread: the executor's, and Fast DDS's and the EventsExecutor's, which deliver
    # the samples and fire the timers (a real-time executor thread alone starves them).
    try:
        _schedule_every_thread(os.SCHED_FIFO, priority)
    except OSError as error:
        if error.errno == errno.EPERM:
            raise RealtimeError('realtime_priority', priority, 'SCHED_FIFO is not permitted '
                                'here: it needs CAP_SYS_NICE or an rtprio limit of at least '
                                f'{priority} (ulimit -r)') from None
        raise RealtimeError('realtime_priority', priority,
                            f'sched_setscheduler failed: {error.strerror}') from None


def normal_scheduling() -> None:
    """Return every thread of the process to normal scheduling (undo ``realtime_priority``)."""
    _schedule_every_thread(os.SCHED_OTHER, 0)


def apply_realtime(priority: int, cpu: int, lock_memory: bool) -> list[str]:
    """
    Put the calling thread's process under the real-time settings asked for.

    :param priority: ``SCHED_FIFO`` priority of every thread of the process, 1..98; 0:
        unchanged
    :param cpu: the CPU to pin every thread of the process to; -1: unchanged
    :param lock_memory: lock the process's memory into RAM
    :return: what was done, in words (empty if nothing was asked for)
    :raises RealtimeError: naming the setting, the value and why it cannot be had
    """
    done = []
    if lock_memory:
        _lock_memory()
        done.append('memory locked')
    if cpu >= 0:
        _pin(cpu)
        done.append(f'pinned to CPU {cpu}')
    if priority > 0:
        _prioritize(priority)
        done.append(f'SCHED_FIFO priority {priority}')
    return done
