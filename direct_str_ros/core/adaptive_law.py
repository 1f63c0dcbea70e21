"""
The direct adaptive law: controller gains adapted from the tracking error alone.

The controller is ``u = theta^T phi``, and its gains follow
``d(theta)/dt = -sgn(b) * Gamma * phi * e`` with ``e = y - y_m`` and a diagonal ``Gamma``.
The equations take ``theta``, ``phi`` and ``Gamma``'s diagonal as arrays of any length ``p``;
the lesson's controller is ``u = k_y*y + k_r*r``: ``phi = [y, r]``, ``theta = [k_y, k_r]``,
``Gamma = diag(gamma_y, gamma_r)`` (:class:`AdaptiveLawConfig`, whose fields are the
controller's parameters). Nothing here estimates the plant's coefficients; only the sign of
its gain ``b`` (the control direction) is known.

The robust modifications the lesson points to are options of the same law, all off by
default (then the arithmetic is exactly the plain law's):

- ``dead_zone`` d >= 0: the error that drives adaptation is ``e_d = sgn(e)*max(|e| - d, 0)``,
  the continuous dead zone (no adaptation while ``|e| <= d``, and no jump in the update at
  the zone's edge, unlike the original switched dead zone of Peterson & Narendra 1982);
- ``normalization`` nu >= 0: the gradient term divided by ``m^2 = 1 + nu*phi^T phi``
  (``1 + nu*(y^2 + r^2)`` for the lesson);
- ``leakage``: ``sigma`` (Ioannou & Kokotovic 1983): ``dtheta/dt = ... - leakage_gain*theta``,
  or ``e_modification`` (Narendra & Annaswamy 1987): ``... - leakage_gain*|e|*theta``
  (explicit Euler is unstable once the leakage times the step reaches 2: sigma's
  ``leakage_gain`` must be < ``2*rate_hz``, :func:`require_stable_leakage`);
- projection onto the box ``low <= theta <= high`` (for the lesson
  ``[gain_y_min, gain_y_max] x [gain_r_min, gain_r_max]``): a rate component that points out
  of the box at its boundary is set to zero (the projection operator for a box and a diagonal
  Gamma, Ioannou & Sun 1996 sec. 4.4), and the Euler step is projected onto the box, the
  Gamma^-1-weighted orthogonal projection; neither increases the distance of the gains to
  any point of the box, the ideal gains included, so the Lyapunov argument holds as long as
  the box contains them;
- ``anti_windup`` ``conditional`` (the default): while the control is limited, the rate
  component that would push the computed control further into the limit is set to zero
  ("conditional updating": adapting while the actuator is saturated winds the gains up,
  Astrom & Wittenmark, Adaptive Control, 2nd ed., on practical issues); ``none`` adapts as
  if the limit were not there.

``adapt`` false keeps the gains fixed from the start (commissioning, or fixed against
adaptive control); the controller's tick honours it (:mod:`.controller`).

The equations are plain functions of numbers and NumPy arrays over :class:`LawSettings`
(:func:`control`, :func:`gain_rate`, :func:`integrate_gains`), so that the controller node
and the offline loop (pure Python or compiled with numba) run the same arithmetic. Each sum
runs from the first entry on and each component is computed on its own, so that for
``p = 2`` every floating-point operation is the one of the scalar formulas, in their order.
"""

from dataclasses import dataclass
import math
from typing import NamedTuple, Sequence

from direct_str_ros.core.validation import ParameterError, require_finite, require_number
import numpy as np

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


class LawSettings(NamedTuple):
    """
    The numbers the adaptive law's equations take (a tuple, so numba compiles them).

    ``gamma``, ``low`` and ``high`` have one entry per regressor entry, ``p`` in all: tuples
    of floats, as :meth:`AdaptiveLawConfig.settings` builds them (numba reads a tuple's
    entries without the reference counts it takes on an array held in a tuple: the
    compiled loop runs about a third faster), or 1-D arrays.
    """

    #: the known sign of the plant gain, +1.0 or -1.0
    sign_b: float
    #: ``Gamma``'s diagonal, each entry > 0
    gamma: Sequence[float]
    #: the index of the leakage in :data:`LEAKAGES`
    leakage: int
    leakage_gain: float
    #: the dead zone's half width, >= 0
    dead_zone: float
    #: nu of ``m^2 = 1 + nu*phi^T phi``, >= 0
    normalization: float
    #: the projection box's lower corner (-inf: no bound)
    low: Sequence[float]
    #: the projection box's upper corner (inf: no bound)
    high: Sequence[float]
    #: the index of the anti-windup in :data:`ANTI_WINDUPS`
    anti_windup: int
    #: False: the controller keeps its gains fixed (no adaptation at all)
    adapt: bool


@dataclass(frozen=True)
class AdaptiveLawConfig:
    """
    Configuration of the lesson's adaptive law, ``phi = [y, r]``, ``theta = [k_y, k_r]``.

    Field names are the controller's parameter names.
    """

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
    #: False: run with the initial (or resumed) gains fixed, no adaptation
    adapt: bool = True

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
        if not isinstance(self.adapt, (bool, np.bool_)):
            raise ParameterError('adapt', self.adapt, 'must be true or false')
        object.__setattr__(self, 'adapt', bool(self.adapt))

    def settings(self) -> LawSettings:
        """
        Return what the law's equations take: ``Gamma``'s diagonal and the box as tuples.

        :return: the settings, for ``phi = [y, r]``
        """
        return LawSettings(
            float(self.sign_b), (self.gamma_y, self.gamma_r), LEAKAGES.index(self.leakage),
            self.leakage_gain, self.dead_zone, self.normalization,
            (self.gain_y_min, self.gain_r_min), (self.gain_y_max, self.gain_r_max),
            ANTI_WINDUPS.index(self.anti_windup), self.adapt)

    def initial_theta(self) -> np.ndarray:
        """
        Return the initial gains as the law's parameter vector.

        :return: ``[initial_gain_y, initial_gain_r]``
        """
        return np.array([self.initial_gain_y, self.initial_gain_r])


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
            f'must be < {EULER_LEAKAGE_LIMIT:g}*rate_hz = {EULER_LEAKAGE_LIMIT * rate_hz:g} with '
            'sigma leakage (each tick multiplies the gains by 1 - leakage_gain/rate_hz, at '
            'least 1 in magnitude beyond: the explicit Euler step diverges)')


def control(theta: np.ndarray, phi: Sequence[float]) -> float:
    """
    Return the control ``u = theta^T phi`` (``k_y*y + k_r*r`` for the lesson).

    The sum runs from the first product on: ``theta[0]*phi[0] + theta[1]*phi[1] + ...``.

    :param theta: the gains, ``p`` entries
    :param phi: the regressor, ``p`` entries (an array, or a tuple of floats)
    :return: the control
    """
    u = theta[0] * phi[0]
    for i in range(1, len(theta)):
        u += theta[i] * phi[i]
    return u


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


def _squares(phi: Sequence[float]) -> float:
    """Return ``phi^T phi``, the sum from the first square on."""
    squares = phi[0] * phi[0]
    for i in range(1, len(phi)):
        squares += phi[i] * phi[i]
    return squares


def _error_terms(law: LawSettings, phi: Sequence[float], e: float) -> tuple[float, float, bool]:
    """Return ``(e_d, m^2, inside)``: the dead-zone error, ``m^2``, True inside the zone."""
    e_d = dead_zone_error(e, law.dead_zone)
    m2 = 1.0 + law.normalization * _squares(phi) if law.normalization > 0.0 else 1.0
    return e_d, m2, law.dead_zone > 0.0 and e_d == 0.0


def _component_rate(law: LawSettings, i: int, gain: float, regressor: float, e_d: float,
                    m2: float) -> float:
    """Return component ``i`` of :func:`gain_rate` outside the dead zone."""
    rate = -law.sign_b * law.gamma[i] * regressor * e_d
    if law.normalization > 0.0:
        rate = rate / m2
    if law.leakage == SIGMA_LEAKAGE:
        rate = rate - law.leakage_gain * gain
    elif law.leakage == E_MODIFICATION:
        rate = rate - law.leakage_gain * abs(e_d) * gain
    return rate


def gain_rate(law: LawSettings, theta: np.ndarray, phi: Sequence[float],
              e: float) -> np.ndarray:
    """
    Return ``d(theta)/dt``: the direct law with its robust modifications.

    Component ``i`` is ``-sgn(b)*gamma_i*phi_i*e_d``, divided by ``m^2`` with normalization,
    minus ``leakage_gain*theta_i`` (sigma) or ``leakage_gain*|e_d|*theta_i``
    (e-modification); all zero inside the dead zone.

    :param law: the adaptation settings
    :param theta: the gains now (for leakage), ``p`` entries
    :param phi: the regressor, ``p`` entries (an array, or a tuple of floats)
    :param e: the tracking error ``y - y_m``
    :return: the gain rates, before projection and anti-windup (a new array)
    """
    rate = np.zeros(len(theta))
    e_d, m2, inside = _error_terms(law, phi, e)
    if not inside:  # no adaptation at all inside the dead zone
        for i in range(len(theta)):
            rate[i] = _component_rate(law, i, theta[i], phi[i], e_d, m2)
    return rate


def _constrained_rate(rate: float, gain: float, low: float, high: float, regressor: float,
                      saturation: int, anti_windup: int) -> float:
    """Zero a rate that points out of the box at its boundary, or deeper into saturation."""
    if (gain >= high and rate > 0.0) or (gain <= low and rate < 0.0):
        return 0.0
    if anti_windup == CONDITIONAL_ANTI_WINDUP and saturation != 0 and \
            saturation * rate * regressor > 0.0:
        return 0.0
    return rate


def _euler_gain(law: LawSettings, i: int, gain: float, regressor: float, e_d: float,
                m2: float, inside: bool, dt: float, saturation: int) -> float:
    """Return gain ``i`` after the Euler step with the constrained rate, not yet projected."""
    rate = 0.0 if inside else _component_rate(law, i, gain, regressor, e_d, m2)
    rate = _constrained_rate(rate, gain, law.low[i], law.high[i], regressor, saturation,
                             law.anti_windup)
    return gain + rate * dt


def integrate_gains(law: LawSettings, theta: np.ndarray, phi: Sequence[float], e: float,
                    dt: float, saturation: int) -> bool:
    """
    Integrate the gains over ``dt`` (explicit Euler, projected); refuse a non-finite update.

    :param law: the adaptation settings
    :param theta: the gains before the update, ``p`` entries; updated in place, and only if
        every new gain is finite
    :param phi: the regressor, ``p`` entries (an array, or a tuple of floats)
    :param e: the tracking error ``y - y_m``
    :param dt: the integration step, seconds
    :param saturation: how the control of this tick was limited: +1 lowered to the upper
        limit, -1 raised to the lower one, 0 not (see ``control_limits.limit_control``)
    :return: True if the gains were updated; False, ``theta`` untouched, when the update
        would have made a gain non-finite
    """
    e_d, m2, inside = _error_terms(law, phi, e)
    # Every new gain is checked before any is written; each is computed again to be written
    # (the same operations, so the same bits): no array to allocate in a tick.
    for i in range(len(theta)):
        if not math.isfinite(_euler_gain(law, i, theta[i], phi[i], e_d, m2, inside, dt,
                                         saturation)):
            return False
    # The Euler step projected onto the box (a clamp, for a box and a diagonal Gamma).
    for i in range(len(theta)):
        theta[i] = min(max(_euler_gain(law, i, theta[i], phi[i], e_d, m2, inside, dt,
                                       saturation), law.low[i]), law.high[i])
    return True


def clamp_integration_step(measured: float, nominal: float) -> float:
    """
    Return the step to integrate the gains over: the measured interval, clamped.

    :param measured: the measured time since the previous tick, seconds
    :param nominal: the nominal sample period, seconds
    :return: ``measured`` limited to ``[0, MAX_STEP_PERIODS * nominal]``
    """
    return min(max(measured, 0.0), MAX_STEP_PERIODS * nominal)
