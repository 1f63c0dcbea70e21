"""
The direct adaptive law: controller gains adapted from the tracking error alone.

The controller is ``u = k_y*y + k_r*r = theta^T phi`` with ``phi = [y, r]``, and its gains
follow ``d(theta)/dt = -sgn(b) * Gamma * phi * e`` with ``e = y - y_m`` and
``Gamma = diag(gamma_y, gamma_r)``. Nothing here estimates the plant's ``a`` or ``b``; only
the sign of ``b`` (the control direction) is known.

The equations are plain functions of floats (:func:`control`, :func:`gain_rate`,
:func:`integrate_gains`) over :class:`LawSettings`, so that the controller node (through
:class:`DirectAdaptiveLaw`) and the offline loop (pure Python or compiled with numba) run the
same arithmetic.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from direct_str_ros.core.validation import ParameterError, require_finite

#: The gains integrate over at most this many nominal periods in one tick, so a stalled
#: loop (a late tick after a pause) cannot make one huge, destabilising gain jump.
MAX_STEP_PERIODS = 2.0


@dataclass(frozen=True)
class AdaptiveLawConfig:
    """Configuration of the adaptive law; field names are the controller's parameter names."""

    gamma_y: float = 1.5
    gamma_r: float = 1.5
    sign_b: int = 1
    initial_gain_y: float = 0.0
    initial_gain_r: float = 0.0

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        for name in ('gamma_y', 'gamma_r'):
            value = require_finite(name, getattr(self, name))
            if value <= 0.0:
                raise ParameterError(
                    name, getattr(self, name), 'must be > 0 (adaptation gains are positive)')
            object.__setattr__(self, name, value)
        if isinstance(self.sign_b, bool) or self.sign_b not in (1, -1):
            raise ParameterError(
                'sign_b', self.sign_b, 'must be +1 or -1 (the known sign of the plant gain b)')
        object.__setattr__(self, 'sign_b', int(self.sign_b))
        for name in ('initial_gain_y', 'initial_gain_r'):
            object.__setattr__(self, name, require_finite(name, getattr(self, name)))

    def settings(self) -> 'LawSettings':
        """
        Return what the law's equations take, as plain numbers.

        :return: the settings
        """
        return LawSettings(float(self.sign_b), self.gamma_y, self.gamma_r)


class LawSettings(NamedTuple):
    """The numbers the adaptive law's equations take (a tuple, so numba can compile them)."""

    #: the known sign of the plant gain b, +1.0 or -1.0
    sign_b: float
    #: adaptation gain of k_y
    gamma_y: float
    #: adaptation gain of k_r
    gamma_r: float


def control(gain_y: float, gain_r: float, y: float, r: float) -> float:
    """
    Return the control ``u = k_y*y + k_r*r``.

    :param gain_y: the feedback gain k_y
    :param gain_r: the feedforward gain k_r
    :param y: the measured plant output
    :param r: the reference command
    :return: the control
    """
    return gain_y * y + gain_r * r


def gain_rate(law: LawSettings, y: float, r: float, e: float) -> tuple[float, float]:
    """
    Return ``(dk_y/dt, dk_r/dt) = -sgn(b) * Gamma * phi * e`` with ``phi = [y, r]``.

    :param law: the adaptation settings
    :param y: the measured plant output (first regressor entry)
    :param r: the reference command (second regressor entry)
    :param e: the tracking error ``y - y_m``
    :return: the gain rates
    """
    return -law.sign_b * law.gamma_y * y * e, -law.sign_b * law.gamma_r * r * e


def integrate_gains(law: LawSettings, gain_y: float, gain_r: float, y: float, r: float,
                    e: float, dt: float) -> tuple[float, float, bool]:
    """
    Integrate the gains over ``dt`` (explicit Euler); refuse an update that is not finite.

    :param law: the adaptation settings
    :param gain_y: k_y before the update
    :param gain_r: k_r before the update
    :param y: the measured plant output
    :param r: the reference command
    :param e: the tracking error ``y - y_m``
    :param dt: the integration step, seconds
    :return: ``(k_y, k_r, adapted)``: the new gains, or the old ones with ``adapted`` False
        when the update would have made a gain non-finite
    """
    rate_y, rate_r = gain_rate(law, y, r, e)
    new_y = gain_y + rate_y * dt
    new_r = gain_r + rate_r * dt
    if math.isfinite(new_y) and math.isfinite(new_r):
        return new_y, new_r, True
    return gain_y, gain_r, False


@dataclass(frozen=True)
class ControllerStep:
    """What one controller tick produced."""

    #: the control ``u = k_y*y + k_r*r``, computed with the gains before this tick's update
    control: float
    #: the tracking error ``e = y - y_m`` of the inputs
    tracking_error: float
    #: the feedback gain after the update
    gain_y: float
    #: the feedforward gain after the update
    gain_r: float
    #: False when the update would have made a gain non-finite and was discarded
    adapted: bool


def clamp_integration_step(measured: float, nominal: float) -> float:
    """
    Return the step to integrate the gains over: the measured interval, clamped.

    :param measured: the measured time since the previous tick, seconds
    :param nominal: the nominal sample period, seconds
    :return: ``measured`` limited to ``[0, MAX_STEP_PERIODS * nominal]``
    """
    return min(max(measured, 0.0), MAX_STEP_PERIODS * nominal)


class DirectAdaptiveLaw:
    """
    The adjustable controller ``u = k_y*y + k_r*r`` and its gains, updated by the direct law.

    :param config: adaptation gains, control direction and initial gains
    """

    def __init__(self, config: AdaptiveLawConfig) -> None:
        self._config = config
        self._settings = config.settings()
        self._gain_y = config.initial_gain_y
        self._gain_r = config.initial_gain_r

    @property
    def config(self) -> AdaptiveLawConfig:
        """Return the configuration in force."""
        return self._config

    @property
    def gains(self) -> tuple[float, float]:
        """Return the current gains ``(k_y, k_r)``."""
        return self._gain_y, self._gain_r

    def reconfigure(self, config: AdaptiveLawConfig) -> None:
        """
        Use new adaptation gains and control direction; the current gains are kept.

        :param config: the new configuration (its initial gains apply at the next reset)
        """
        self._config = config
        self._settings = config.settings()

    def reset(self) -> None:
        """Return the gains to the configured initial gains."""
        self._gain_y = self._config.initial_gain_y
        self._gain_r = self._config.initial_gain_r

    def control(self, y: float, r: float) -> float:
        """
        Return ``u = k_y*y + k_r*r`` with the current gains.

        :param y: the measured plant output
        :param r: the reference command
        :return: the control
        """
        return control(self._gain_y, self._gain_r, y, r)

    def gain_rate(self, y: float, r: float, e: float) -> tuple[float, float]:
        """
        Return ``(dk_y/dt, dk_r/dt)`` of the law (see :func:`gain_rate`).

        :param y: the measured plant output (first regressor entry)
        :param r: the reference command (second regressor entry)
        :param e: the tracking error ``y - y_m``
        :return: the gain rates
        """
        return gain_rate(self._settings, y, r, e)

    def step(self, y: float, r: float, y_m: float, dt: float) -> ControllerStep:
        """
        Compute the control from the current gains, then integrate the gains over ``dt``.

        :param y: the measured plant output
        :param r: the reference command
        :param y_m: the reference-model output
        :param dt: the integration step in seconds (see :func:`clamp_integration_step`)
        :return: the control, the tracking error and the updated gains
        """
        e = y - y_m
        u = control(self._gain_y, self._gain_r, y, r)
        self._gain_y, self._gain_r, adapted = integrate_gains(
            self._settings, self._gain_y, self._gain_r, y, r, e, dt)
        return ControllerStep(u, e, self._gain_y, self._gain_r, adapted)
