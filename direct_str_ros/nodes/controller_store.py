"""
The controller's gain store in the node: checks, resume, periodic saves, other writers.

:class:`ControllerStore` is the one part of the controller node that handles its
``gain_store``: the file's check at configure (a regular file of bounded size, or none yet;
stale temporaries of interrupted saves removed), the resume at the first activation after a
configure, the periodic saves on a steady (wall-clock) timer, the saves at deactivate,
shutdown and destruction, and the body of ``~/save_gains``. It keeps the bookkeeping of whose
the file is: the periodic saves never overwrite a store this controller did not write (other
settings, another law, not a gain store, or changed by another writer since its last save);
they stop with a WARN naming the file, and ``~/save_gains`` overwrites it on the operator's
word. The law stays outside: the node hands it what to save, the settings it belongs to and
how to resume it. The file format is :mod:`.gain_store`'s.
"""

import os
from pathlib import Path
from typing import Any, Callable, Optional

from direct_str_ros.core.validation import MAX_TIMER_PERIOD, ParameterError, require_between
from direct_str_ros.nodes.gain_store import (
    file_identity, FileIdentity, GainStoreError, MAX_STORE_BYTES, parse_store, read_store,
    remove_stale_temporaries, save_store, StoreFileError, StoreSettings)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node


def check_store_parameters(store: str, period: float) -> None:
    """
    Check the rules of ``gain_store`` and ``gain_store_period`` (no file is opened).

    :param store: the ``gain_store`` parameter ('' for none)
    :param period: the ``gain_store_period`` parameter
    :raises ParameterError: if the directory is missing or not writable, or the period <= 0
    """
    if not store:
        return
    directory = Path(store).parent
    if not directory.is_dir() or not os.access(directory, os.W_OK):
        raise ParameterError('gain_store', store, 'its directory must exist and be writable')
    require_between('gain_store_period', period, MIN_STORE_PERIOD, MAX_TIMER_PERIOD,
                    'each save is a written, fsynced and renamed file')


#: The shortest period of the store's saves: a hundred a second (1e-12 s made a thousand).
MIN_STORE_PERIOD = 0.01


class ControllerStore:
    """
    A controller's gain store: what the node calls at its transitions and its service.

    :param node: the controller node (its logger and its timers)
    :param path: the store
    :param period: wall-clock seconds between the periodic saves
    :param settings: returns the settings what is learned now belongs to
    :param snapshot: returns what to save: ``(k_y, k_r)`` or ``(parameters, covariance)``
    :param restore: resumes what :func:`~.gain_store.parse_store` read; returns what it
        resumed, in words, for the log
    """

    def __init__(self, node: Node, path: Path, period: float,
                 settings: Callable[[], StoreSettings], snapshot: Callable[[], tuple],
                 restore: Callable[[tuple], str]) -> None:
        self._node = node
        self.path = path
        self._period = period
        self._settings, self._snapshot, self._restore = settings, snapshot, restore
        self._timer = None
        #: why the last save failed or was not done (None: it was done)
        self.problem: Optional[str] = None
        # The store file this controller may replace (None: there was none), and why it may
        # not (set when the file is not one it wrote: only ~/save_gains then overwrites it).
        self._expected: Optional[FileIdentity] = None
        self._foreign: Optional[str] = None

    @staticmethod
    def check_file(node: Node, store: str) -> None:
        """
        Refuse a store that is not a regular file of bounded size; remove stale temporaries.

        :param node: the controller (for its log)
        :param store: the ``gain_store`` parameter ('' for none)
        :raises ParameterError: if the file cannot be a gain store
        """
        if not store:
            return
        for removed in remove_stale_temporaries(Path(store)):
            node.get_logger().info(f'removed {removed}, left by an interrupted save')
        try:
            read_store(Path(store))
        except StoreFileError as error:
            raise ParameterError('gain_store', store, 'must be a regular file of at most '
                                 f'{MAX_STORE_BYTES} bytes, or not exist yet: '
                                 f'{error.reason}') from None

    def resume(self, restore: bool = True) -> bool:
        """
        Resume what the store holds if it is for these settings; learn whose the file is.

        :param restore: False: only learn whose the file is (the operator's ``~/reset`` took
            the place of the resume; the saves then replace a file of this controller's
            settings, not another's)
        :return: True if something was resumed
        """
        path, logger = self.path, self._node.get_logger()
        try:
            found = read_store(path)
            if found is None:
                self._expected = self._foreign = None
                raise GainStoreError(f'{path}: no stored gains yet')
            content, identity = found
            ours = identity == self._expected  # the file this controller last wrote
            self._expected, self._foreign = identity, None
            try:
                values = parse_store(path, content, self._settings())
            except GainStoreError as error:
                if not ours:  # someone else's: the periodic saves leave it alone
                    self._foreign = str(error)
                raise
        except GainStoreError as error:
            if isinstance(error, StoreFileError):  # it became one since the configure
                self._foreign = str(error)
            logger.warning(f'gain store not used: {error}; starting from the initial values')
            return False
        if not restore:
            logger.info(f'not resumed from {path}: ~/reset chose the initial values')
            return False
        logger.info(f'resumed {self._restore(values)} from {path}')
        return True

    def start(self) -> None:
        """Start the periodic saves (steady time: a stalled simulated clock still saves)."""
        if self._timer is None:
            self._timer = self._node.create_timer(
                self._period, self.save, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def stop(self) -> None:
        """Stop the periodic saves."""
        if self._timer is not None:
            self._node.destroy_timer(self._timer)
            self._timer = None

    def save(self, force: bool = False) -> bool:
        """
        Save what is learned; without ``force``, only over a file this controller wrote.

        :param force: overwrite whatever the store holds (``~/save_gains``)
        :return: True if saved
        """
        path, logger = self.path, self._node.get_logger()
        try:
            if not force:
                current = file_identity(path)
                if self._foreign is None and current is not None and \
                        current != self._expected:
                    self._foreign = (f'{path} was changed by another writer since this '
                                     'controller last wrote it (another controller sharing '
                                     'it?)')
                if self._foreign is not None and current is not None:
                    problem = (f'gain store not overwritten: {self._foreign}; ~/save_gains '
                               'overwrites it')
                    if problem != self.problem:
                        logger.warning(problem)
                    self.problem = problem
                    return False
            self._expected = save_store(path, self._snapshot(), self._settings())
        except (OSError, ValueError) as error:
            problem = f'cannot save the gain store {path}: {error}'
            if problem != self.problem:
                logger.error(problem)
            self.problem = problem
            return False
        if force and self._foreign is not None:
            logger.warning(f'gain store {path} overwritten on request; it held: '
                           f'{self._foreign}')
        self._foreign = self.problem = None
        return True

    def save_on_request(self, response: Any) -> Any:
        """
        Answer ``~/save_gains``: save now, over whatever the store holds.

        :param response: the ``std_srvs/Trigger`` response to fill in
        :return: the response
        """
        response.success = self.save(force=True)
        response.message = f'gains saved to {self.path}' if response.success else self.problem
        return response
