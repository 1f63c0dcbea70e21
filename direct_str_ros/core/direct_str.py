"""
The simple direct self-tuner of Astrom and Wittenmark (Adaptive Control, 2nd ed., Alg. 3.3).

For a plant of order ``n`` and pole excess ``d0`` whose zeros are all cancelled, the desired
closed loop ``A_m y = q^(d0) A_m(1) u_c`` (with observer ``A_o`` of degree ``d0 - 1``) is
reached by the controller ``R u = T u_c - S y``, and the plant satisfies the model

::

    y(t) = R* u_f(t - d0) + S* y_f(t - d0),   u_f = u / (A_o* A_m*),   y_f = y / (A_o* A_m*)

whose coefficients are the controller's own: ``R* = r_0 + r_1 q^-1 + ... + r_(n-1) q^-(n-1)``
(not monic: ``r_0`` estimates the plant's ``b_0``) and ``S*`` of the same degree. The
self-tuner estimates ``theta = [r_0, ..., r_(n-1), s_0, ..., s_(n-1)]`` directly by recursive
least squares with forgetting, and computes the control from the estimates at once, with
``T* = A_o* A_m(1)``: no plant model, no design step.

What the book leaves to the implementer, and the choices made here:

- the estimate is updated first and the control computed with the new estimate (the
  algorithm's order: step 1, then step 2);
- actuator limits: the control is ``u = sat(v)``, ``r_0 v(t) = T* u_c(t) - S* y(t) -
  (R* - r_0) u(t)`` with the *applied* (limited) past controls, the RST anti-windup form with
  the anti-windup observer ``A_aw* = 1`` (the book's remedy for windup in an RST controller:
  the controller's state is driven by the limited control), so the controller and the
  filtered regressor see what the actuator did;
- ``|r_0|`` is kept at least ``leading_coefficient_min`` from zero on the side of the known
  sign of ``b_0`` (the book's Remark 3: an estimate ``r_0 = 0`` makes the law non-causal);
- the covariance stays bounded: after each update, if ``trace(P)`` exceeds
  ``covariance_max`` times the number of parameters, ``P`` is scaled down to that trace
  (forgetting without excitation otherwise makes ``P`` grow as ``lambda^-t``).

Plain functions over NumPy arrays in :class:`StrState`, so that the node and the offline loop
run the same arithmetic. No rclpy.
"""

from dataclasses import dataclass
import functools
import math
from typing import Any, Mapping, NamedTuple, Optional, Sequence

from direct_str_ros.core.validation import (
    ParameterError, require_finite, require_finite_sequence, require_positive)
import numpy as np


def polynomial_product(first: Sequence[float], second: Sequence[float]) -> tuple[float, ...]:
    """
    Return the coefficients of the product of two monic polynomials in ``q^-1``.

    :param first: ``[c_1, ..., c_k]`` of ``1 + c_1 q^-1 + ... + c_k q^-k``
    :param second: the same for the other factor
    :return: the product's coefficients after its leading 1
    """
    product = np.convolve(np.concatenate([[1.0], first]), np.concatenate([[1.0], second]))
    return tuple(float(value) for value in product[1:])


#: After a restart of the filters from rest, the estimation waits until what the restart cut
#: off the memory of ``1/(A_o* A_m*)`` weighs at most this much of it (:func:`settle_ticks`).
SETTLE_TOLERANCE = 1.0e-6
#: The longest that wait may be, samples (poles within about 1e-5 of the unit circle).
MAX_SETTLE_TICKS = 1_000_000


@functools.lru_cache(maxsize=64)
def settle_ticks(regressor_filter: tuple[float, ...],
                 tolerance: float = SETTLE_TOLERANCE) -> int:
    """
    Return ``m``: the samples after which ``1/(1 + f_1 q^-1 + ... + f_k q^-k)`` forgets its start.

    A filter restarted from rest at ``t0`` gives, at ``t``, the filtered signal less
    ``sum_(j > t - t0) h_j x(t - j)``: the tail of its impulse response ``h`` the restart cut
    off. ``m`` is the smallest count with ``sum_(j >= m) |h_j| <= tolerance * sum_j |h_j|``,
    so from ``m`` samples after a restart on a filtered sample differs from the one the
    filter would have given by at most ``tolerance`` of the signals' size. The filter is
    stable (the roots of ``A_o*`` and ``A_m*``, checked so), so ``h`` decays geometrically;
    it is followed until its state is below what the sum's floats resolve (at most
    :data:`MAX_SETTLE_TICKS` samples).

    :param regressor_filter: ``[f_1, ..., f_k]`` (``StrSettings.regressor_filter``)
    :param tolerance: the fraction of the impulse response's l1 norm that may be cut off
    :return: ``m`` (1 for no filter: the sample itself)
    """
    k = len(regressor_filter)
    history = [0.0] * k  # h(t - 1), ..., h(t - k)
    magnitudes, total = [], 0.0
    while True:
        h = (0.0 if magnitudes else 1.0) - sum(
            c * past for c, past in zip(regressor_filter, history))
        magnitudes.append(abs(h))
        total += abs(h)
        history = [h] + history[:-1]
        if len(magnitudes) > k and max(map(abs, history), default=0.0) <= 1e-17 * total:
            break
        if len(magnitudes) >= MAX_SETTLE_TICKS:  # not forgotten yet: the longest wait
            return MAX_SETTLE_TICKS
    tail = 0.0
    for m in range(len(magnitudes) - 1, -1, -1):
        tail += magnitudes[m]
        if tail > tolerance * total:
            return m + 1
    return 0


#: The largest plant order ``str_order`` the self-tuner estimates for.
MAX_STR_ORDER = 10
#: The largest pole excess ``str_delay``.
MAX_STR_DELAY = 10


#: The default desired response ``model_denominator_q``: Example 3.7's A_m, designed for
#: h = 0.5 s (omega_n = 1 rad/s, zeta = 0.7), that is for :data:`DEFAULT_DESIGN_RATE_HZ`.
DEFAULT_MODEL_DENOMINATOR_Q = (-1.3205, 0.4966)
DEFAULT_DESIGN_RATE_HZ = 2.0


def desired_response(model_denominator_q: Sequence[float],
                     rate_hz: float) -> tuple[float, float]:
    """
    Return what ``A_m`` asks of the closed loop at a sample rate, in continuous time.

    Each root z of ``A_m`` is the sampled image of the continuous pole ``s = ln(z) * rate``;
    the one of the smallest natural frequency ``|s|`` is taken as the response's (for lightly
    damped roots the smallest ``|Re s|``, the slowest decay, may be another). The same
    polynomial at another rate asks for a response that many times faster or slower.

    :param model_denominator_q: ``[a_m1, ..., a_mn]`` of the monic ``A_m``, roots inside the
        unit circle (a root at 0, deadbeat, is infinitely fast)
    :param rate_hz: the sample rate, Hz
    :return: ``(omega_n, zeta)`` of that pole: rad/s, and its damping ratio
        (``(inf, nan)`` if every root is at 0)
    """
    roots = np.roots(np.concatenate([[1.0], np.asarray(model_denominator_q, dtype=float)]))
    roots = roots[roots != 0.0]
    if roots.size == 0:
        return math.inf, math.nan
    poles = np.log(roots.astype(complex)) * rate_hz
    slowest = poles[np.argmin(np.abs(poles))]
    return float(abs(slowest)), float(-slowest.real / abs(slowest))


def design_rate_advice(values: Mapping[str, Any]) -> Optional[str]:
    """
    Say so when the default ``A_m`` is to run at a rate it was not designed for.

    The default desired response is Example 3.7's for h = 0.5 s; the same polynomial at
    another rate asks for a closed loop that many times faster (or slower), with the
    defaults' order and initial estimate besides (on the lesson's plant at 500 Hz the loop
    diverged within 11 ticks).

    :param values: the controller's parameter values by name (``model_denominator_q`` and
        ``rate_hz``, the rate the law is to run at, among them)
    :return: the warning, or None if there is nothing to say
    """
    model, rate_hz = [float(value) for value in values['model_denominator_q']], \
        values['rate_hz']
    if rate_hz == DEFAULT_DESIGN_RATE_HZ or tuple(model) != DEFAULT_MODEL_DENOMINATOR_Q:
        return None
    designed, zeta = desired_response(model, DEFAULT_DESIGN_RATE_HZ)
    asked, _ = desired_response(model, rate_hz)
    return (f"model_denominator_q = {model} is its default, Example 3.7's desired response "
            f'for rate_hz {DEFAULT_DESIGN_RATE_HZ:g} (omega_n = {designed:.3g} rad/s, zeta = '
            f'{zeta:.2g}); at rate_hz {rate_hz:g} it asks for omega_n = {asked:.3g} rad/s: set '
            'model_denominator_q (with str_order and initial_parameters) for this loop '
            '(docs/direct_str.md)')


@dataclass(frozen=True)
class DirectStrConfig:
    """Configuration of the direct self-tuner; field names are the controller's parameters."""

    str_order: int = 2
    str_delay: int = 1
    model_denominator_q: Sequence[float] = DEFAULT_MODEL_DENOMINATOR_Q
    observer_q: Sequence[float] = ()
    forgetting: float = 1.0
    covariance_initial: float = 100.0
    covariance_max: float = 1.0e6
    initial_parameters: Sequence[float] = (1.0, 0.0, 0.0, 0.0)
    leading_coefficient_min: float = 1.0e-3
    sign_b: int = 1

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        for name, high in (('str_order', MAX_STR_ORDER), ('str_delay', MAX_STR_DELAY)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
                raise ParameterError(name, value, f'must be a whole number in 1..{high}')
        n, d0 = self.str_order, self.str_delay
        model = require_finite_sequence('model_denominator_q', self.model_denominator_q)
        if len(model) != n:
            raise ParameterError('model_denominator_q', list(model),
                                 f'must have str_order = {n} coefficients [a_m1, ..., a_mn]')
        roots = np.roots(np.concatenate([[1.0], model]))
        if np.any(np.abs(roots) >= 1.0):
            raise ParameterError('model_denominator_q', list(model),
                                 'must be stable: every root of q^n + a_m1 q^(n-1) + ... + '
                                 f'a_mn inside the unit circle (roots {np.round(roots, 6)})')
        if 1.0 + sum(model) == 0.0:
            raise ParameterError('model_denominator_q', list(model), 'A_m(1) must not be 0')
        observer = require_finite_sequence('observer_q', self.observer_q)
        if len(observer) != d0 - 1:
            raise ParameterError('observer_q', list(observer),
                                 f'must have str_delay - 1 = {d0 - 1} coefficients '
                                 '(A_o of degree d0 - 1; empty for d0 = 1)')
        if observer and np.any(np.abs(np.roots(np.concatenate([[1.0], observer]))) >= 1.0):
            raise ParameterError('observer_q', list(observer),
                                 'must be stable: every root inside the unit circle')
        forgetting = require_finite('forgetting', self.forgetting)
        if not 0.0 < forgetting <= 1.0:
            raise ParameterError('forgetting', forgetting, 'must be in (0, 1]')
        initial = require_positive('covariance_initial', self.covariance_initial)
        bound = require_positive('covariance_max', self.covariance_max)
        if bound < initial:
            raise ParameterError('covariance_max', bound,
                                 f'must be >= covariance_initial ({initial:g})')
        floor = require_positive('leading_coefficient_min', self.leading_coefficient_min)
        if isinstance(self.sign_b, bool) or self.sign_b not in (1, -1):
            raise ParameterError('sign_b', self.sign_b,
                                 'must be +1 or -1 (the known sign of the plant gain b_0)')
        parameters = require_finite_sequence('initial_parameters', self.initial_parameters)
        if len(parameters) != 2 * n:
            raise ParameterError('initial_parameters', list(parameters),
                                 f'must have 2*str_order = {2 * n} entries [r0, ..., '
                                 f'r{n - 1}, s0, ..., s{n - 1}]')
        if self.sign_b * parameters[0] < floor:
            raise ParameterError('initial_parameters', list(parameters),
                                 f'r0 must be at least leading_coefficient_min ({floor:g}) '
                                 'on the side of sign_b')
        for name, value in (('model_denominator_q', model), ('observer_q', observer),
                            ('forgetting', forgetting), ('covariance_initial', initial),
                            ('covariance_max', bound), ('leading_coefficient_min', floor),
                            ('initial_parameters', parameters)):
            object.__setattr__(self, name, value)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """Return ``('r0', ..., 's0', ...)``: the labels of the estimated parameters."""
        n = self.str_order
        return tuple(f'r{i}' for i in range(n)) + tuple(f's{i}' for i in range(n))

    @property
    def t0(self) -> float:
        """Return ``A_m(1)``, the gain of ``T* = A_o* A_m(1)``."""
        return 1.0 + sum(self.model_denominator_q)

    def settings(self) -> 'StrSettings':
        """
        Return the numbers the self-tuner's equations take.

        :return: the settings
        """
        regressor_filter = polynomial_product(self.observer_q, self.model_denominator_q)
        return StrSettings(
            self.str_order, self.str_delay, np.array(regressor_filter),
            np.array(self.observer_q, dtype=float), self.t0, self.forgetting,
            self.covariance_max * 2 * self.str_order, self.leading_coefficient_min,
            float(self.sign_b),
            # the regressor's oldest sample, t - d0 - n + 1, that many samples after a restart
            settle_ticks(regressor_filter) + self.str_order + self.str_delay - 2)


class StrSettings(NamedTuple):
    """The numbers of the self-tuner's equations."""

    order: int
    delay: int
    #: coefficients after the leading 1 of the regressor filter ``A_o* A_m*``
    regressor_filter: np.ndarray
    #: ``A_o*`` after its leading 1
    observer: np.ndarray
    #: ``A_m(1)``
    t0: float
    forgetting: float
    #: the largest trace ``P`` may keep
    trace_max: float
    leading_min: float
    sign_b: float
    #: the ticks with the estimation off after the signals were restarted from rest, so that
    #: the first estimation step regresses on filtered samples the restart left within
    #: :data:`SETTLE_TOLERANCE` (``settle_ticks + n + d0 - 2``)
    refill: int


class StrState(NamedTuple):
    """The self-tuner's state (arrays, updated in place); index 0 is the newest sample."""

    theta: np.ndarray
    covariance: np.ndarray
    #: past applied controls u(t-1), u(t-2), ... (``order - 1`` of them, at least 1)
    u: np.ndarray
    #: past outputs y(t-1), ... and commands u_c(t-1), ... (for S* and T*)
    y: np.ndarray
    u_c: np.ndarray
    #: filtered u_f(t-1), ..., and y_f(t), y_f(t-1), ... (regressor and filter memory)
    u_f: np.ndarray
    y_f: np.ndarray


def str_state(config: DirectStrConfig) -> StrState:
    """
    Return the initial state: the initial parameters, ``P = covariance_initial * I``, rest.

    :param config: the configuration
    :return: the state
    """
    n, d0 = config.str_order, config.str_delay
    depth = n + d0 + len(config.observer_q) + 1  # regressor lags and filter memory
    return StrState(
        np.array(config.initial_parameters, dtype=float),
        config.covariance_initial * np.eye(2 * n), np.zeros(max(n, 1)), np.zeros(max(n, 1)),
        np.zeros(max(d0, 1)), np.zeros(depth), np.zeros(depth))


def _shift_in(history: np.ndarray, value: float) -> None:
    """Push ``value`` as the newest entry of ``history``; the oldest falls out."""
    for i in range(history.shape[0] - 1, 0, -1):
        history[i] = history[i - 1]
    history[0] = value


def _filtered(settings: StrSettings, history: np.ndarray, value: float) -> float:
    """Return ``value / (A_o* A_m*)`` at this step from the filter's past outputs."""
    total = value
    for i in range(settings.regressor_filter.shape[0]):
        total -= settings.regressor_filter[i] * history[i]
    return total


def regressor(settings: StrSettings, state: StrState) -> np.ndarray:
    """
    Return ``phi(t) = [u_f(t-d0), ..., u_f(t-d0-n+1), y_f(t-d0), ..., y_f(t-d0-n+1)]``.

    Taken before this step's filtered output is shifted in: ``u_f[0]`` is ``u_f(t-1)`` and
    ``y_f[0]`` is ``y_f(t-1)``.

    :param settings: the settings
    :param state: the state
    :return: the regressor (a new array)
    """
    n, d0 = settings.order, settings.delay
    phi = np.empty(2 * n)
    for i in range(n):
        phi[i] = state.u_f[d0 - 1 + i]
        phi[n + i] = state.y_f[d0 - 1 + i]
    return phi


def rls_update(settings: StrSettings, state: StrState, phi: np.ndarray, y: float) -> float:
    """
    Update ``theta`` and ``P`` by recursive least squares with forgetting; bound ``P``, ``r0``.

    :param settings: the settings
    :param state: the state (``theta`` and ``covariance`` updated in place)
    :param phi: the regressor
    :param y: the output the model predicts
    :return: the prediction error ``y - phi^T theta`` before the update
    """
    theta, p = state.theta, state.covariance
    m = theta.shape[0]
    error = y
    for i in range(m):
        error -= phi[i] * theta[i]
    p_phi = np.zeros(m)
    for i in range(m):
        for j in range(m):
            p_phi[i] += p[i, j] * phi[j]
    denominator = settings.forgetting
    for i in range(m):
        denominator += phi[i] * p_phi[i]
    for i in range(m):
        theta[i] += p_phi[i] / denominator * error
    trace = 0.0
    for i in range(m):
        for j in range(m):
            p[i, j] = (p[i, j] - p_phi[i] * p_phi[j] / denominator) / settings.forgetting
        trace += p[i, i]
    if trace > settings.trace_max:
        scale = settings.trace_max / trace
        for i in range(m):
            for j in range(m):
                p[i, j] *= scale
    if settings.sign_b * theta[0] < settings.leading_min:
        theta[0] = settings.sign_b * settings.leading_min
    return error


def rst_control(settings: StrSettings, state: StrState, y: float, u_c: float) -> float:
    """
    Return ``v`` from ``r_0 v = T* u_c(t) - S* y(t) - (R* - r_0) u(t)`` (past u applied).

    :param settings: the settings
    :param state: the state (the current estimate and the past signals)
    :param y: the output ``y(t)``
    :param u_c: the command ``u_c(t)``
    :return: the control before the actuator's limits
    """
    n = settings.order
    theta = state.theta
    command = u_c
    for i in range(settings.observer.shape[0]):
        command += settings.observer[i] * state.u_c[i]
    total = settings.t0 * command - theta[n] * y
    for i in range(1, n):
        total -= theta[n + i] * state.y[i - 1] + theta[i] * state.u[i - 1]
    return total / theta[0]


def str_step(settings: StrSettings, state: StrState, y: float, u_c: float,
             adapt: bool) -> tuple[float, float]:
    """
    Run the self-tuner's step at a fresh sample ``y(t)``: estimate (if ``adapt``), then control.

    Call :func:`str_applied` with the control the actuator applied before the next step.

    :param settings: the settings
    :param state: the state, updated in place
    :param y: the output ``y(t)``
    :param u_c: the command ``u_c(t)``
    :param adapt: False to keep the estimate (the filters run on)
    :return: ``(v, prediction error)``: the control before limits, and ``y - phi^T theta``
    """
    phi = regressor(settings, state)
    if adapt:
        error = rls_update(settings, state, phi, y)
    else:
        error = y - float(phi @ state.theta)
    _shift_in(state.y_f, _filtered(settings, state.y_f, y))
    v = rst_control(settings, state, y, u_c)
    _shift_in(state.y, y)
    _shift_in(state.u_c, u_c)
    return v, error


def str_applied(settings: StrSettings, state: StrState, u: float) -> None:
    """
    Record the control the actuator applied at this step (the limited one).

    :param settings: the settings
    :param state: the state, updated in place
    :param u: the applied control
    """
    _shift_in(state.u_f, _filtered(settings, state.u_f, u))
    _shift_in(state.u, u)


def covariance_summary(state: StrState) -> tuple[float, float]:
    """
    Return the covariance's trace and smallest eigenvalue (for diagnostics).

    :param state: the state
    :return: ``(trace, smallest eigenvalue)``; the eigenvalue is NaN if ``P`` is not finite
    """
    p = state.covariance
    if not np.all(np.isfinite(p)):  # (the eigenvalues of a non-finite P are not defined)
        return float(np.trace(p)), float('nan')
    symmetric = 0.5 * (p + p.T)
    return float(np.trace(p)), float(np.linalg.eigvalsh(symmetric)[0])


def is_finite_state(state: StrState) -> bool:
    """
    Return whether the estimate and the covariance are finite.

    :param state: the state
    :return: True when every entry is finite
    """
    return bool(np.all(np.isfinite(state.theta)) and np.all(np.isfinite(state.covariance)))
