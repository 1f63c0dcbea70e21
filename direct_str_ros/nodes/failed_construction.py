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
                # (a node whose own rclpy construction failed has nothing to destroy)
                with contextlib.suppress(Exception):
                    self.destroy_node()
            raise
    return wrapped
