"""
A node whose construction fails is destroyed at once, while its context is alive.

A node's ``__init__`` that raises (a refused parameter at start) leaves a half-built node
with its rcl handle, reachable from the exception's traceback. Left to the garbage collector,
it is finalized whenever a collection runs, possibly after its context was shut down; there
``rmw_destroy_node`` destroyed the DDS participant under the GIL while a discovery listener
still ran, and the process hung for good (seen in CI). :func:`destroyed_on_failure` wraps an
``__init__`` so that a failure destroys the node before the exception propagates.
"""

import contextlib
import functools
from typing import Any, Callable


def destroyed_on_failure(init: Callable[..., None]) -> Callable[..., None]:
    """
    Wrap a node class's ``__init__``: if it raises, destroy the node, then re-raise.

    Nested wrappers (a subclass's and its base's) destroy it once.

    :param init: the ``__init__`` to wrap
    :return: the wrapped ``__init__``
    """
    @functools.wraps(init)
    def wrapped(self: Any, *args: Any, **kwargs: Any) -> None:
        try:
            init(self, *args, **kwargs)
        except BaseException:
            if not self.__dict__.get('_failed_construction', False):
                self.__dict__['_failed_construction'] = True
                _destroy_half_built(self)
            raise
    return wrapped


def _destroy_half_built(node: Any) -> None:
    """
    Destroy a node whose ``__init__`` failed, however little of it was built.

    The node's own ``destroy_node`` may need what its ``__init__`` did not get to (a
    parameter refused at its declaration stops it before the shell's attributes exist): if it
    fails, rclpy's own ``destroy_node`` (the first one up the class's ancestry defined in
    rclpy: the lifecycle node's or the node's) releases the rcl handles anyway, so that no
    half-built node keeps its DDS participant alive until a garbage collection.
    """
    try:
        node.destroy_node()
        return
    except Exception:
        pass
    for cls in type(node).__mro__:
        if cls.__module__.startswith('rclpy.') and 'destroy_node' in cls.__dict__:
            # (a node whose own rclpy construction failed has nothing to destroy)
            with contextlib.suppress(Exception):
                cls.destroy_node(node)
            return
