"""
The direct adaptive law: controller gains adapted from the tracking error alone.

The controller is ``u = k_y*y + k_r*r = theta^T phi`` with ``phi = [y, r]``, and its gains
follow ``d(theta)/dt = -sgn(b) * Gamma * phi * e`` with ``e = y - y_m`` and
``Gamma = diag(gamma_y, gamma_r)``. Nothing here estimates the plant's ``a`` or ``b``; only
the sign of ``b`` (the control direction) is known.

The robust modifications the lesson points to are options of the same law, all off by
default (then the arithmetic is exactly the plain law's):

- ``dead_zone`` d >= 0: the error that drives adaptation is ``e_d = sgn(e)*max(|e| - d, 0)``,
  the continuous dead zone (no adaptation while ``|e| <= d``, and no jump in the update at
  the zone's edge, unlike the original switched dead zone of Peterson & Narendra 1982);
- ``normalization`` nu >= 0: the gradient term divided by ``m^2 = 1 + nu*(y^2 + r^2)``;
- ``leakage``: ``sigma`` (Ioannou & Kokotovic 1983): ``dk/dt = ... - leakage_gain*k``, or
  ``e_modification`` (Narendra & Annaswamy 1987): ``dk/dt = ... - leakage_gain*|e|*k``
  (explicit Euler is unstable once the leakage times the step reaches 2: sigma's
  ``leakage_gain`` must be < ``2*rate_hz``, :func:`require_stable_leakage`);
- projection onto the box ``[gain_y_min, gain_y_max] x [gain_r_min, gain_r_max]``: a rate
  component that points out of the box at its boundary is set to zero (the projection
  operator for a box and a diagonal Gamma, Ioannou & Sun 1996 sec. 4.4), and the Euler step
  is projected onto the box, the Gamma^-1-weighted orthogonal projection; neither increases
  the distance of the gains to any point of the box, the ideal gains included, so the
  Lyapunov argument holds as long as the box contains them;
- ``anti_windup`` ``conditional`` (the default): while the control is limited, the rate
  component that would push the computed control further into the limit is set to zero
  ("conditional updating": adapting while the actuator is saturated winds the gains up,
  Astrom & Wittenmark, Adaptive Control, 2nd ed., on practical issues); ``none`` adapts as
  if the limit were not there.

The equations are plain functions of floats over :class:`LawSettings` (:func:`control`,
:func:`gain_rate`, :func:`integrate_gains`), so that the controller node and the offline loop
(pure Python or compiled with numba) run the same arithmetic.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple

from direct_str_ros.core.validation import ParameterError, require_finite, require_number

#: The gains integrate over at most this many nominal periods in one tick, so a stalled
#: loop (a late tick after a pause) cannot make one huge, destabilising gain jump.
MAX_STEP_PERIODS = 2.0

#: ``leakage`` options, and their index in :class:`LawSettings`.
LEAKAGES = ('none', 'sigma', 'e_modification')
NO_LEAKAGE, SIGMA_LEAKAGE, E_MODIFICATION = range(len(LEAKAGES))
#: ``anti_windup`` options.
ANTI_WINDUPS = ('none', 'conditional')
NO_ANTI_WINDUP, CONDITIONAL_ANTI_WINDUP = range(len(ANTI_WINDUPS))
#: The explicit Euler step multiplies a leaking gain by ``1 - c`` each tick, ``c`` the
#: leakage times the step; from ``c >= 2`` on, ``|1 - c| >= 1``: the gains do not decay.
EULER_LEAKAGE_LIMIT = 2.0


@dataclass(frozen=True)
class AdaptiveLawConfig:
    """Configuration of the adaptive law; field names are the controller's parameter names."""

    gamma_y: float = 1.5
    gamma_r: float = 1.5
    sign_b: int = 1
    initial_gain_y: float = 0.0
    initial_gain_r: float = 0.0
    leakage: str = 'none'
    leakage_gain: float = 0.0
    dead_zone: float = 0.0
    normalization: float = 0.0
    gain_y_min: float = -math.inf
    gain_y_max: float = math.inf
    gain_r_min: float = -math.inf
    gain_r_max: float = math.inf
    anti_windup: str = 'conditional'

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
        if self.leakage not in LEAKAGES:
            raise ParameterError('leakage', self.leakage, f'must be one of {list(LEAKAGES)}')
        if self.anti_windup not in ANTI_WINDUPS:
            raise ParameterError(
                'anti_windup', self.anti_windup, f'must be one of {list(ANTI_WINDUPS)}')
        for name in ('leakage_gain', 'dead_zone', 'normalization'):
            value = require_finite(name, getattr(self, name))
            if value < 0.0:
                raise ParameterError(name, value, 'must be >= 0')
            object.__setattr__(self, name, value)
        for gain in ('gain_y', 'gain_r'):
            low = require_number(f'{gain}_min', getattr(self, f'{gain}_min'))
            high = require_number(f'{gain}_max', getattr(self, f'{gain}_max'))
            if not low < high:
                raise ParameterError(f'{gain}_max', high,
                                     f'must be greater than {gain}_min ({low:g})')
            initial = require_finite(f'initial_{gain}', getattr(self, f'initial_{gain}'))
            if not low <= initial <= high:
                raise ParameterError(
                    f'initial_{gain}', initial,
                    f'must lie within [{gain}_min, {gain}_max] = [{low:g}, {high:g}]')
            object.__setattr__(self, f'{gain}_min', low)
            object.__setattr__(self, f'{gain}_max', high)
            object.__setattr__(self, f'initial_{gain}', initial)

    def settings(self) -> 'LawSettings':
        """
        Return what the law's equations take, as plain numbers.

        :return: the settings
        """
        return LawSettings(
            float(self.sign_b), self.gamma_y, self.gamma_r, LEAKAGES.index(self.leakage),
            self.leakage_gain, self.dead_zone, self.normalization, self.gain_y_min,
            self.gain_y_max, self.gain_r_min, self.gain_r_max,
            ANTI_WINDUPS.index(self.anti_windup))


def require_stable_leakage(config: AdaptiveLawConfig, rate_hz: float) -> None:
    """
    Refuse a sigma leakage that the explicit Euler step at ``rate_hz`` makes unstable.

    With sigma leakage each tick multiplies the gains by ``1 - leakage_gain/rate_hz`` (besides
    the gradient term): from ``leakage_gain >= 2*rate_hz`` on its magnitude is at least one,
    and the leakage meant to bound the gains makes them oscillate with a growing amplitude.
    e-modification's factor, ``1 - leakage_gain*|e|/rate_hz``, depends on the error, so no
    rule on the parameters alone decides it (the controller warns while it is beyond).

    :param config: the law's configuration
    :param rate_hz: the sample rate the gains are integrated at
    :raises ParameterError: naming ``leakage_gain`` and the bound
    """
    if config.leakage == LEAKAGES[SIGMA_LEAKAGE] and \
            config.leakage_gain >= EULER_LEAKAGE_LIMIT * rate_hz:
        raise ParameterError(
            'leakage_gain', config.leakage_gain,
            f'must be < 2*rate_hz = {EULER_LEAKAGE_LIMIT * rate_hz:g} with sigma leakage (each '
            'tick multiplies the gains by 1 - leakage_gain/rate_hz, at least 1 in magnitude '
            'beyond: the explicit Euler step diverges)')


class LawSettings(NamedTuple):
    """The numbers the adaptive law's equations take (a tuple, so numba can compile them)."""

    sign_b: float
    gamma_y: float
    gamma_r: float
    leakage: int
    leakage_gain: float
    dead_zone: float
    normalization: float
    gain_y_min: float
    gain_y_max: float
    gain_r_min: float
    gain_r_max: float
    anti_windup: int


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


def dead_zone_error(e: float, width: float) -> float:
    """
    Return the error that drives adaptation: ``sgn(e)*max(|e| - width, 0)``.

    :param e: the tracking error
    :param width: the dead zone's half width, >= 0 (0: the error itself)
    :return: the error beyond the zone
    """
    if width == 0.0:
        return e
    if e > width:
        return e - width
    if e < -width:
        return e + width
    return 0.0


def gain_rate(law: LawSettings, gain_y: float, gain_r: float, y: float, r: float,
              e: float) -> tuple[float, float]:
    """
    Return ``(dk_y/dt, dk_r/dt)``: the direct law with its robust modifications.

    :param law: the adaptation settings
    :param gain_y: k_y now (for leakage)
    :param gain_r: k_r now (for leakage)
    :param y: the measured plant output (first regressor entry)
    :param r: the reference command (second regressor entry)
    :param e: the tracking error ``y - y_m``
    :return: the gain rates, before projection and anti-windup
    """
    e_d = dead_zone_error(e, law.dead_zone)
    if law.dead_zone > 0.0 and e_d == 0.0:
        return 0.0, 0.0  # no adaptation at all inside the dead zone
    rate_y = -law.sign_b * law.gamma_y * y * e_d
    rate_r = -law.sign_b * law.gamma_r * r * e_d
    if law.normalization > 0.0:
        m2 = 1.0 + law.normalization * (y * y + r * r)
        rate_y, rate_r = rate_y / m2, rate_r / m2
    if law.leakage == SIGMA_LEAKAGE:
        rate_y, rate_r = rate_y - law.leakage_gain * gain_y, rate_r - law.leakage_gain * gain_r
    elif law.leakage == E_MODIFICATION:
        scale = law.leakage_gain * abs(e_d)
        rate_y, rate_r = rate_y - scale * gain_y, rate_r - scale * gain_r
    return rate_y, rate_r


def _constrained_rate(rate: float, gain: float, low: float, high: float, regressor: float,
                      saturation: int, anti_windup: int) -> float:
    """Zero a rate that points out of the box at its boundary, or deeper into saturation."""
    if (gain >= high and rate > 0.0) or (gain <= low and rate < 0.0):
        return 0.0
    if anti_windup == CONDITIONAL_ANTI_WINDUP and saturation != 0 and \
            saturation * rate * regressor > 0.0:
        return 0.0
    return rate


def integrate_gains(law: LawSettings, gain_y: float, gain_r: float, y: float, r: float,
                    e: float, dt: float, saturation: int) -> tuple[float, float, bool]:
    """
    Integrate the gains over ``dt`` (explicit Euler, projected); refuse a non-finite update.

    :param law: the adaptation settings
    :param gain_y: k_y before the update
    :param gain_r: k_r before the update
    :param y: the measured plant output
    :param r: the reference command
    :param e: the tracking error ``y - y_m``
    :param dt: the integration step, seconds
    :param saturation: how the control of this tick was limited: +1 lowered to the upper
        limit, -1 raised to the lower one, 0 not (see ``control_limits.limit_control``)
    :return: ``(k_y, k_r, adapted)``: the new gains, or the old ones with ``adapted`` False
        when the update would have made a gain non-finite
    """
    rate_y, rate_r = gain_rate(law, gain_y, gain_r, y, r, e)
    rate_y = _constrained_rate(rate_y, gain_y, law.gain_y_min, law.gain_y_max, y, saturation,
                               law.anti_windup)
    rate_r = _constrained_rate(rate_r, gain_r, law.gain_r_min, law.gain_r_max, r, saturation,
                               law.anti_windup)
    new_y = gain_y + rate_y * dt
    new_r = gain_r + rate_r * dt
    if not (math.isfinite(new_y) and math.isfinite(new_r)):
        return gain_y, gain_r, False
    # The Euler step projected onto the box (a clamp, for a box and a diagonal Gamma).
    return (min(max(new_y, law.gain_y_min), law.gain_y_max),
            min(max(new_r, law.gain_r_min), law.gain_r_max), True)


def clamp_integration_step(measured: float, nominal: float) -> float:
    """
    Return the step to integrate the gains over: the measured interval, clamped.

    :param measured: the measured time since the previous tick, seconds
    :param nominal: the nominal sample period, seconds
    :return: ``measured`` limited to ``[0, MAX_STEP_PERIODS * nominal]``
    """
    return min(max(measured, 0.0), MAX_STEP_PERIODS * nominal)


@dataclass(frozen=True)
class ControllerStep:
    """What one step of :class:`DirectAdaptiveLaw` produced."""

    #: the control ``u = k_y*y + k_r*r``, computed with the gains before this step's update
    control: float
    #: the tracking error ``e = y - y_m`` of the inputs
    tracking_error: float
    #: the feedback gain after the update
    gain_y: float
    #: the feedforward gain after the update
    gain_r: float
    #: False when the update would have made a gain non-finite and was discarded
    adapted: bool


class DirectAdaptiveLaw:
    """
    The adjustable controller ``u = k_y*y + k_r*r`` and its gains, without actuator limits.

    The controller node runs the whole tick of :mod:`~direct_str_ros.core.controller`; this
    is the law alone, for analysis and the unit tests of its properties.

    :param config: adaptation gains, control direction, modifications and initial gains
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
        Use new settings; the current gains are kept.

        :param config: the new configuration (its initial gains apply at the next reset)
        """
        self._config = config
        self._settings = config.settings()

    def reset(self) -> None:
        """Return the gains to the configured initial gains."""
        self._gain_y = self._config.initial_gain_y
        self._gain_r = self._config.initial_gain_r

    def gain_rate(self, y: float, r: float, e: float) -> tuple[float, float]:
        """
        Return ``(dk_y/dt, dk_r/dt)`` at the current gains (see :func:`gain_rate`).

        :param y: the measured plant output (first regressor entry)
        :param r: the reference command (second regressor entry)
        :param e: the tracking error ``y - y_m``
        :return: the gain rates
        """
        return gain_rate(self._settings, self._gain_y, self._gain_r, y, r, e)

    def step(self, y: float, r: float, y_m: float, dt: float,
             saturation: int = 0) -> ControllerStep:
        """
        Compute the control from the current gains, then integrate the gains over ``dt``.

        :param y: the measured plant output
        :param r: the reference command
        :param y_m: the reference-model output
        :param dt: the integration step in seconds (see :func:`clamp_integration_step`)
        :param saturation: how the control was limited (for anti-windup), 0 for not
        :return: the control, the tracking error and the updated gains
        """
        e = y - y_m
        u = control(self._gain_y, self._gain_r, y, r)
        self._gain_y, self._gain_r, adapted = integrate_gains(
            self._settings, self._gain_y, self._gain_r, y, r, e, dt, saturation)
        return ControllerStep(u, e, self._gain_y, self._gain_r, adapted)
