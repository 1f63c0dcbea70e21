"""
One tick of the direct self-tuning regulator: estimate, control, actuator limits.

:func:`str_update` is what the controller node runs at each tick with fresh inputs when its
``law`` is ``direct_str``, and what the offline loop runs for the same law: the self-tuner's
step of :mod:`.direct_str` (estimate, then ``v`` from the RST law), the actuator's limits of
:mod:`.control_limits`, and the applied (limited) control fed back into the self-tuner's
state, the RST anti-windup form. An update that would make the estimate or the covariance
non-finite is discarded (the state before it is restored), as the MRAC's is. A plain
function over numbers and arrays (numba compiles it for the offline loop);
:class:`SelfTuningController` keeps its state for the node.
"""

from typing import NamedTuple

from direct_str_ros.core.control_limits import ControlLimits, limit_control
from direct_str_ros.core.controller import ADAPTED, DISCARDED, FROZEN
from direct_str_ros.core.direct_str import (
    covariance_summary, DirectStrConfig, str_applied, str_state, str_step, StrSettings,
    StrState)
import numpy as np

#: What happened to the estimate at a tick: the MRAC's codes (core/controller.py).
__all__ = ['ADAPTED', 'DISCARDED', 'FROZEN', 'SelfTuningController', 'str_update', 'StrTick']


class StrTick(NamedTuple):
    """What one tick of the self-tuner produced."""

    control: float
    prediction_error: float
    saturation: int
    adaptation: int


def _all_finite(values: np.ndarray) -> bool:
    """Return whether every entry is finite (plain loop: numba compiles it)."""
    for value in values.flat:
        if not np.isfinite(value):
            return False
    return True


def str_update(settings: StrSettings, limits: ControlLimits, state: StrState,
               last: np.ndarray, y: float, u_c: float, dt: float, adapt: bool) -> StrTick:
    """
    Run one tick of the self-tuner with fresh inputs; update ``state`` and ``last`` in place.

    :param settings: the self-tuner's settings
    :param limits: the actuator limits
    :param state: the self-tuner's state
    :param last: ``[the control published at the previous tick]`` (for the rate limit)
    :param y: the measured plant output ``y(t)``
    :param u_c: the command ``u_c(t)`` (the reference)
    :param dt: seconds since the previous tick (for the rate limit)
    :param adapt: False to keep the estimate
    :return: the limited control, the prediction error, how it was limited, and whether the
        estimate was updated (:data:`ADAPTED`), kept (:data:`FROZEN`) or its update
        discarded (:data:`DISCARDED`)
    """
    theta, covariance = state.theta.copy(), state.covariance.copy()
    v, error = str_step(settings, state, y, u_c, adapt)
    adaptation = ADAPTED if adapt else FROZEN
    if adapt and not (_all_finite(state.theta) and _all_finite(state.covariance)):
        state.theta[:] = theta
        state.covariance[:, :] = covariance
        adaptation = DISCARDED
    u, saturation = limit_control(limits, v, last[0], dt)
    str_applied(settings, state, u)
    last[0] = u
    return StrTick(u, error, saturation, adaptation)


class SelfTuningController:
    """
    The self-tuner's state between ticks, around :func:`str_update`.

    :param config: the self-tuner's configuration
    :param limits: the actuator limits
    :param safe_control: the control published before the first update
    """

    def __init__(self, config: DirectStrConfig, limits: ControlLimits,
                 safe_control: float) -> None:
        self._config = config
        self._settings = config.settings()
        self._limits = limits
        self._state = str_state(config)
        self._last = np.array([float(safe_control)])

    @property
    def config(self) -> DirectStrConfig:
        """Return the configuration in force."""
        return self._config

    @property
    def parameters(self) -> np.ndarray:
        """Return a copy of the estimate ``[r0, ..., s0, ...]``."""
        return self._state.theta.copy()

    @property
    def covariance(self) -> np.ndarray:
        """Return a copy of the covariance ``P``."""
        return self._state.covariance.copy()

    @property
    def last_control(self) -> float:
        """Return the last control published."""
        return float(self._last[0])

    def covariance_summary(self) -> tuple[float, float]:
        """
        Return the covariance's trace and smallest eigenvalue.

        :return: ``(trace, smallest eigenvalue)``
        """
        return covariance_summary(self._state)

    def reconfigure(self, config: DirectStrConfig, limits: ControlLimits) -> None:
        """
        Use new settings (the estimate, the covariance and the signals' past are kept).

        :param config: the new configuration (its structure, order and delay, is the same)
        :param limits: the actuator limits
        :raises ValueError: for another structure
        """
        if (config.str_order, config.str_delay) != (self._config.str_order,
                                                    self._config.str_delay):
            raise ValueError('str_order and str_delay cannot change while running')
        self._config = config
        self._settings = config.settings()
        self._limits = limits

    def reset(self) -> None:
        """Return the estimate and the covariance to their initial values (signals kept)."""
        fresh = str_state(self._config)
        self._state.theta[:] = fresh.theta
        self._state.covariance[:, :] = fresh.covariance

    def restore(self, parameters: np.ndarray, covariance: np.ndarray) -> None:
        """
        Resume an estimate and its covariance (from the gain store).

        :param parameters: ``[r0, ..., s0, ...]``
        :param covariance: ``P``, square of the same size
        :raises ValueError: if a shape does not fit or a value is not finite
        """
        parameters, covariance = np.asarray(parameters, float), np.asarray(covariance, float)
        m = self._state.theta.shape[0]
        if parameters.shape != (m,) or covariance.shape != (m, m):
            raise ValueError(f'a stored estimate of {parameters.shape[0]} parameters does not '
                             f'fit this self-tuner ({m}: 2*str_order)')
        if not (np.all(np.isfinite(parameters)) and np.all(np.isfinite(covariance))):
            raise ValueError('the stored estimate is not finite')
        self._state.theta[:] = parameters
        self._state.covariance[:, :] = covariance

    def hold(self, u: float) -> None:
        """
        Record a control published without the law (safe control while waiting or stale).

        The self-tuner's signals are not advanced: it resumes where its samples stopped.

        :param u: the control published
        """
        self._last[0] = u

    def update(self, y: float, u_c: float, dt: float, adapt: bool) -> StrTick:
        """
        Run one tick with fresh inputs.

        :param y: the measured plant output
        :param u_c: the command
        :param dt: seconds since the previous tick
        :param adapt: False to keep the estimate
        :return: see :func:`str_update`
        """
        with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
            return str_update(self._settings, self._limits, self._state, self._last, y, u_c,
                              dt, adapt)
