"""
The direct adaptive law: controller gains adapted from the tracking error alone.

The controller is ``u = k_y*y + k_r*r = theta^T phi`` with ``phi = [y, r]``, and its gains
follow ``d(theta)/dt = -sgn(b) * Gamma * phi * e`` with ``e = y - y_m`` and
``Gamma = diag(gamma_y, gamma_r)``. Nothing here estimates the plant's ``a`` or ``b``; only
the sign of ``b`` (the control direction) is known.

Robust modifications (leakage, dead zone, projection, normalization) change the gain rate;
they slot in as :data:`RateModification` callables passed to :class:`DirectAdaptiveLaw`,
so the nodes do not change when one is added.
"""

from dataclasses import dataclass
import math
from typing import Callable, Sequence

from direct_str_ros.validation import ParameterError, require_finite

#: A modification of the gain rate: ``(rate, gains, phi, e) -> rate``, each pair ``(y, r)``.
RateModification = Callable[
    [tuple[float, float], tuple[float, float], tuple[float, float], float], tuple[float, float]]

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
    The adjustable controller ``u = k_y*y + k_r*r`` and its direct update law.

    :param config: adaptation gains, control direction and initial gains
    :param modifications: gain-rate modifications applied in order after the nominal law
    """

    def __init__(self, config: AdaptiveLawConfig,
                 modifications: Sequence[RateModification] = ()) -> None:
        self._config = config
        self._modifications = tuple(modifications)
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
        return self._gain_y * y + self._gain_r * r

    def gain_rate(self, y: float, r: float, e: float) -> tuple[float, float]:
        """
        Return ``(dk_y/dt, dk_r/dt)``: the nominal law, then every modification.

        :param y: the measured plant output (first regressor entry)
        :param r: the reference command (second regressor entry)
        :param e: the tracking error ``y - y_m``
        :return: the gain rates
        """
        c = self._config
        rate = (-c.sign_b * c.gamma_y * y * e, -c.sign_b * c.gamma_r * r * e)
        for modification in self._modifications:
            rate = modification(rate, self.gains, (y, r), e)
        return rate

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
        u = self.control(y, r)
        rate_y, rate_r = self.gain_rate(y, r, e)
        gain_y = self._gain_y + rate_y * dt
        gain_r = self._gain_r + rate_r * dt
        adapted = math.isfinite(gain_y) and math.isfinite(gain_r)
        if adapted:
            self._gain_y, self._gain_r = gain_y, gain_r
        return ControllerStep(u, e, self._gain_y, self._gain_r, adapted)
