"""
The simulated uncertain plant: a strictly proper linear plant of any order, scheduled.

The plant is the only place where its coefficients exist. Per schedule interval it is the
first-order ``dy/dt = a*y + b*u`` (the lesson's, with ``schedule_a``/``schedule_b``) or a
transfer function of order ``n`` (``schedule_numerators``/``schedule_denominators``, see
:mod:`~direct_str_ros.core.transfer_function`), realized in the observer canonical form so
that ``y = x_1`` stays continuous across a schedule change. Its input ``u`` is held over
each sample (zero-order hold) and its state is advanced with the exact discretization, split
at every schedule breakpoint inside the step, so the simulation is exact for any sample
rate: the first-order plant by its scalar exponential (:func:`advance_output`), with an
actuator by its exact block-triangular step (:func:`zoh_matrices`), any other order (with
the actuator in series, if any) by the table of exact steps of
:mod:`~direct_str_ros.core.exact_steps`.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence

from direct_str_ros.core.discretization import zoh_coefficients
from direct_str_ros.core.exact_steps import (
    advance_state, empty_table, ExactSteps, KEPT_STEPS, schedule_index)
from direct_str_ros.core.measurement_channel import channel_step
from direct_str_ros.core.sample_period import period_ns, seconds
from direct_str_ros.core.step_memo import memo_keep, memo_row, step_memo
from direct_str_ros.core.transfer_function import (
    first_order, realization, series, TransferFunction)
from direct_str_ros.core.validation import (
    MAX_ANGULAR_FREQUENCY, ParameterError, require_finite, require_finite_sequence)
import numpy as np


def actuator_exponential(damping: float, tau: float) -> tuple[float, float, float, float]:
    """
    Return ``expm(tau*N)``, ``N = [[0, 1], [-1, -2*zeta]]``: the actuator's free motion.

    In the actuator's own time ``wn*t`` and the state ``[p, v/wn]``. In closed form, for
    every damping ratio: with ``tau*N = m*I + K``, ``m = -zeta*tau`` and
    ``K^2 = tau^2*(zeta^2 - 1)*I``, ``expm(tau*N) = exp(m)*(cos(w)*I + sin(w)/w*K)`` with
    ``w = tau*sqrt(1 - zeta^2)`` below critical damping, ``cosh`` and ``sinh`` at and above
    it, and its two real modes once they have parted (``tau*sqrt(zeta^2 - 1) > 1``), each
    exponent formed without cancellation. A plain function of floats (numba compiles it).

    :param damping: the damping ratio ``zeta``, > 0
    :param tau: the step in the actuator's time, ``wn*h`` >= 0
    :return: the matrix's entries ``(pp, pw, wp, ww)`` (``w`` is ``v/wn``)
    """
    if tau == 0.0:
        return 1.0, 0.0, 0.0, 1.0
    zeta = damping
    if zeta < 1.0:
        omega = tau * math.sqrt((1.0 - zeta) * (1.0 + zeta))
        cosine = math.cos(omega)
        sine = tau * (math.sin(omega) / omega if omega > 0.0 else 1.0)  # sin(w)/w*tau
    else:
        # sqrt(zeta^2 - 1), without cancellation near 1 or overflow far above it
        q = math.sqrt((zeta - 1.0) * (zeta + 1.0)) if zeta < 2.0 else \
            zeta * math.sqrt((1.0 - 1.0 / zeta) * (1.0 + 1.0 / zeta))
        d = tau * q
        if d > 1.0:  # two real modes, exp(-tau/g) and exp(-tau*g)
            g = zeta + q
            slow, fast = math.exp(-tau / g), math.exp(-tau * g)
            return ((slow * g - fast / g) / (2.0 * q), (slow - fast) / (2.0 * q),
                    (fast - slow) / (2.0 * q), (fast * g - slow / g) / (2.0 * q))
        cosine = math.cosh(d)
        sine = tau * (math.sinh(d) / d if d > 0.0 else 1.0)
    decay = math.exp(-zeta * tau)
    return (decay * (cosine + zeta * sine), decay * sine, -decay * sine,
            decay * (cosine - zeta * sine))


def zoh_matrices(a: float, b: float, natural_frequency: float, damping: float,
                 h: float) -> np.ndarray:
    """
    Return the exact ZOH step of the plant with an actuator: ``x+ = Phi x + Gamma u``.

    The state is ``x = [y, p, v]``: ``dy/dt = a*y + b*p`` with the actuator's position ``p``,
    ``dp/dt = v``, ``dv/dt = wn^2*(u - p) - 2*zeta*wn*v`` (unit DC gain). ``[Phi, Gamma]`` is
    the top of ``expm([[A, B], [0, 0]] * h)``, exact to rounding for every accepted ``wn``,
    damping and step (tested against a 60-digit matrix exponential from 0.1 to 1e12 rad/s and
    damping ratios to 1e6, to 1e-12 of each row; a lightly damped actuator over very many of
    its periods is as exact as the phase ``wn*h`` itself).

    The matrix is block triangular: the plant ``a*h`` over the actuator with its input, which
    in the actuator's time (``tau = wn*h``, velocity ``v/wn``) has entries of order ``tau``.
    The diagonal blocks are taken exactly (``exp(a*h)`` and :func:`actuator_exponential`),
    the coupling row ``F = int_0^1 exp(a*h*(1 - s)) [1, 0, 0] expm(B*s) ds`` by scaling and
    squaring: its Taylor series at ``2^-k`` of the step (norm <= 1/2), then ``k`` doublings
    ``F(2t) = exp(a*t)*F(t) + F(t)*expm(B*t)``, each with the exact diagonal blocks of its
    length. (Scaling and squaring of the whole matrix lost ``exp(a*h)`` to rounding once
    ``wn*h`` was large: at 1e8 rad/s the plant became an integrator.) A plain function of
    numbers and arrays (numba compiles it).

    :param a: the plant coefficient
    :param b: the plant input gain
    :param natural_frequency: the actuator's ``wn``, rad/s, > 0
    :param damping: the actuator's damping ratio, > 0
    :param h: the step, seconds, >= 0
    :return: a 3x4 array ``[Phi | Gamma]``
    """
    zeta, alpha, tau = damping, a * h, natural_frequency * h
    norm = max(abs(alpha), tau * (2.0 + 2.0 * zeta))  # of the diagonal blocks
    if not norm < math.inf:  # a*h overflowed: the plant diverges
        return np.full((3, 4), math.nan)
    halvings, scale = 0, 1.0
    while norm > 0.5:
        norm *= 0.5
        scale *= 0.5
        halvings += 1
    # The coupling row at 2^-halvings of the step, times 2^halvings (its Taylor series with
    # the coupling [1, 0, 0]): sum over n of S_n/n!, S_(n+1) = a*S_n + [1, 0, 0] B^n.
    small_alpha, small_tau = alpha * scale, tau * scale
    power_p, power_w, power_u = 1.0, 0.0, 0.0  # [1, 0, 0] B^n
    sum_p, sum_w, sum_u = 1.0, 0.0, 0.0  # S_n
    row_p, row_w, row_u = 1.0, 0.0, 0.0
    factorial = 1.0
    for n in range(2, 22):
        power_p, power_w, power_u = (-small_tau * power_w,
                                     small_tau * (power_p - 2.0 * zeta * power_w),
                                     small_tau * power_w)
        sum_p = small_alpha * sum_p + power_p
        sum_w = small_alpha * sum_w + power_w
        sum_u = small_alpha * sum_u + power_u
        factorial *= n
        row_p += sum_p / factorial
        row_w += sum_w / factorial
        row_u += sum_u / factorial
    # Doublings; the row stays divided by the length (halved each time): no overflow.
    for _ in range(halvings):
        plant = math.exp(alpha * scale)
        pp, pw, wp, ww = actuator_exponential(zeta, tau * scale)
        row_p, row_w, row_u = (0.5 * (plant * row_p + row_p * pp + row_w * wp),
                               0.5 * (plant * row_w + row_p * pw + row_w * ww),
                               0.5 * (plant * row_u + row_p * (1.0 - pp) - row_w * wp
                                      + row_u))
        scale *= 2.0
    pp, pw, wp, ww = actuator_exponential(zeta, tau)
    coupling = b * h
    step = np.zeros((3, 4))
    step[0, 0] = math.exp(alpha)
    step[0, 1] = coupling * row_p
    step[0, 2] = coupling * row_w / natural_frequency
    step[0, 3] = coupling * row_u
    # the actuator's rows; its input column is (I - E)[1, 0]: unit DC gain
    step[1, 1], step[1, 2], step[1, 3] = pp, pw / natural_frequency, 1.0 - pp
    step[2, 1] = natural_frequency * wp
    step[2, 2] = ww
    step[2, 3] = -natural_frequency * wp
    return step


def advance_with_actuator(memo: np.ndarray, times: Sequence[float], a: Sequence[float],
                          b: Sequence[float], natural_frequency: float, damping: float,
                          state: np.ndarray, u: float, t_start: float, t_end: float) -> float:
    """
    Advance ``state = [y, p, v]`` exactly over ``[t_start, t_end]`` with ``u`` held.

    Split at every schedule breakpoint inside the interval, as :func:`advance_output`.

    :param memo: the plant's memo of steps (:func:`plant_memo`)
    :param times: the schedule's interval start times
    :param a: the plant coefficient of each interval
    :param b: the plant input gain of each interval
    :param natural_frequency: the actuator's ``wn``, rad/s
    :param damping: the actuator's damping ratio
    :param state: ``[y, p, v]``, updated in place
    :param u: the control, held over the interval
    :param t_start: start of the interval, seconds since the plant started
    :param t_end: end of the interval
    :return: the output ``y`` at ``t_end``
    """
    t = t_start
    index = schedule_index(times, t)
    while True:
        boundary = times[index + 1] if index + 1 < len(times) else t_end
        segment_end = min(boundary, t_end)
        h = segment_end - t
        row, found = memo_row(memo, a[index], b[index], h)
        if not found:
            step = zoh_matrices(a[index], b[index], natural_frequency, damping, h)
            for i in range(3):
                for j in range(4):
                    memo[row, 1 + 4 * i + j] = step[i, j]
            memo_keep(memo, row, h)
        y = apply_zoh(memo[row, 1:], state, u)
        if segment_end >= t_end:
            return y
        t = segment_end
        index += 1


def apply_zoh(step: np.ndarray, state: np.ndarray, u: float) -> float:
    """
    Apply one exact step ``x+ = Phi x + Gamma u`` to ``state = [y, p, v]`` in place.

    :param step: ``[Phi | Gamma]`` of :func:`zoh_matrices`, row by row (12 values)
    :param state: the state, updated in place
    :param u: the held input
    :return: the new ``y``
    """
    y = step[0] * state[0] + step[1] * state[1] + step[2] * state[2] + step[3] * u
    p = step[4] * state[0] + step[5] * state[1] + step[6] * state[2] + step[7] * u
    v = step[8] * state[0] + step[9] * state[1] + step[10] * state[2] + step[11] * u
    state[0], state[1], state[2] = y, p, v
    return y


_MASK = (1 << 64) - 1
#: The largest noise seed: the counter of a sample is ``seed << 33`` with the tick's bits
#: below, so seeds of up to 31 bits give distinct streams (a larger one would share its
#: stream with the seed 2^31 smaller). Past 2^32 ticks (2^33 for the losses) the tick's
#: bits reach the seed's: a seed's stream goes on as another seed's.
MAX_NOISE_SEED = (1 << 31) - 1


def _splitmix64(x: int) -> int:
    x = (x + 0x9E3779B97F4A7C15) & _MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK
    return x ^ (x >> 31)


def measurement_noise(seed: int, tick: int) -> float:
    """
    Return the standard normal noise sample of a tick: a function of ``(seed, tick)`` only.

    Counter-based (splitmix64, then Box-Muller), so a run is reproducible whatever the order
    in which samples are drawn, in any process, and lockstep runs stay byte-identical.

    :param seed: the noise seed, >= 0
    :param tick: the tick index
    :return: a sample of N(0, 1)
    """
    first = _splitmix64((seed << 33) ^ (2 * tick))
    second = _splitmix64((seed << 33) ^ (2 * tick + 1))
    u1 = ((first >> 11) + 1) * 2.0 ** -53  # in (0, 1]
    u2 = (second >> 11) * 2.0 ** -53
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def dropout_draw(seed: int, tick: int) -> float:
    """
    Return the uniform draw in [0, 1) that decides whether a tick's measurement is lost.

    Counter-based like :func:`measurement_noise` (from another stream of the same seed).

    :param seed: the seed, >= 0
    :param tick: the tick index
    :return: the draw; the sample is lost when it is below ``measurement_dropout``
    """
    return (_splitmix64(((seed << 33) ^ tick) + 0x5DEECE66D) >> 11) * 2.0 ** -53


def advance_output(memo: np.ndarray, times: Sequence[float], a: Sequence[float],
                   b: Sequence[float], y: float, u: float, t_start: float, t_end: float) -> float:
    """
    Return the plant output at ``t_end`` from ``y`` at ``t_start`` with ``u`` held between.

    The interval is split at every schedule breakpoint inside it and each piece is advanced
    with the exact discretization, so the result is exact even when ``a`` and ``b`` change
    between two samples. A plain function (the offline loop compiles it with numba).

    :param memo: the plant's memo of steps (:func:`plant_memo`): each piece's
        ``(phi, gamma)`` is looked up there if it keeps scalar steps (the very numbers
        :func:`zoh_coefficients` returns), else computed
    :param times: the schedule's interval start times
    :param a: the plant coefficient of each interval
    :param b: the plant input gain of each interval
    :param y: the output at ``t_start``
    :param u: the control input, held over the interval
    :param t_start: start of the interval, seconds since the plant started
    :param t_end: end of the interval, >= ``t_start``
    :return: the output at ``t_end``
    """
    t = t_start
    index = schedule_index(times, t)
    kept = memo[SCALAR_STEPS] > 0.0
    while True:
        boundary = times[index + 1] if index + 1 < len(times) else t_end
        segment_end = min(boundary, t_end)
        h = segment_end - t
        if kept:
            row, found = memo_row(memo, a[index], b[index], h)
            if not found:
                memo[row, 1], memo[row, 2] = zoh_coefficients(a[index], b[index], h)
                memo_keep(memo, row, h)
            phi, gamma = memo[row, 1], memo[row, 2]
        else:
            phi, gamma = zoh_coefficients(a[index], b[index], h)
        y = phi * y + gamma * u
        if segment_end >= t_end:
            return y
        t = segment_end
        index += 1


#: The longest measurement delay accepted, ticks.
MAX_MEASUREMENT_DELAY = 100000
#: The largest actuator natural frequency (rad/s) and damping ratio accepted: the range in
#: which the exact step is tested (:func:`zoh_matrices`); far beyond it ``wn*h*zeta``
#: would overflow.
MAX_ACTUATOR_FREQUENCY = 1e12
MAX_ACTUATOR_DAMPING = 1e6


class ScheduleLengthError(ParameterError):
    """The schedule's arrays are each valid but have different lengths."""


#: The highest plant order accepted (the observer form's conditioning grows with the order).
MAX_ORDER = 8
#: The first-order shorthand's defaults: the lesson's plant (``b / (s - a)`` per interval).
DEFAULT_A = (-0.6, -1.0)
DEFAULT_B = (1.2, 0.8)
#: The same plant as transfer functions: numerator ``[b]``, denominator ``[-a]``.
DEFAULT_NUMERATORS = DEFAULT_B
DEFAULT_DENOMINATORS = (0.6, 1.0)


@dataclass(frozen=True)
class PlantConfig:
    """
    Configuration of the plant; field names are the plant node's parameter names.

    ``schedule_times[i]`` is the time (seconds since the plant started) from which the
    ``i``-th plant holds, until the next entry. A plant of order ``n`` (``order``) is given
    per interval by ``n`` numerator coefficients in ``schedule_numerators`` (highest power of
    ``s`` first) and ``n`` denominator coefficients ``[d_1, ..., d_n]`` of the monic
    ``s^n + d_1 s^(n-1) + ... + d_n`` in ``schedule_denominators``, one interval after the
    other. ``schedule_a``/``schedule_b`` are the first-order shorthand ``b / (s - a)``: the
    transfer-function form is in force when it differs from its default (the lesson's plant
    written as transfer functions), and then the shorthand must keep its default (giving both
    forms is refused). The rest makes the plant show why robustness matters; the defaults
    leave it the lesson's plant: unmodelled second-order actuator dynamics with unit DC gain
    between ``u`` and the plant (``actuator_natural_frequency`` > 0), a sinusoidal
    disturbance and seeded Gaussian noise on the measured output, and a constant disturbance
    added to ``u``.
    """

    initial_output: float = 0.0
    schedule_times: Sequence[float] = (0.0, 20.0)
    schedule_a: Sequence[float] = DEFAULT_A
    schedule_b: Sequence[float] = DEFAULT_B
    order: int = 1
    schedule_numerators: Sequence[float] = DEFAULT_NUMERATORS
    schedule_denominators: Sequence[float] = DEFAULT_DENOMINATORS
    actuator_natural_frequency: float = 0.0
    actuator_damping_ratio: float = 1.0
    output_disturbance_amplitude: float = 0.0
    output_disturbance_frequency: float = 0.0
    output_noise_stddev: float = 0.0
    noise_seed: int = 0
    input_disturbance: float = 0.0
    measurement_delay: int = 0
    measurement_dropout: float = 0.0

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        object.__setattr__(
            self, 'initial_output', require_finite('initial_output', self.initial_output))
        order = self.order
        if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= MAX_ORDER:
            raise ParameterError('order', order, f'must be a whole number from 1 to {MAX_ORDER}')
        times = require_finite_sequence('schedule_times', self.schedule_times)
        a = require_finite_sequence('schedule_a', self.schedule_a)
        b = require_finite_sequence('schedule_b', self.schedule_b)
        numerators = require_finite_sequence('schedule_numerators', self.schedule_numerators)
        denominators = require_finite_sequence('schedule_denominators',
                                               self.schedule_denominators)
        if not times:
            raise ParameterError('schedule_times', list(times), 'must have at least one entry')
        if times[0] != 0.0:
            raise ParameterError(
                'schedule_times', list(times), 'the first entry must be 0.0 (start of the run)')
        for earlier, later in zip(times, times[1:]):
            if later <= earlier:
                raise ParameterError('schedule_times', list(times), 'must be strictly increasing')
        transfer_form = (numerators != DEFAULT_NUMERATORS
                         or denominators != DEFAULT_DENOMINATORS)
        if transfer_form:
            for name, values, default in (('schedule_a', a, DEFAULT_A),
                                          ('schedule_b', b, DEFAULT_B)):
                if values != default:
                    raise ParameterError(
                        name, list(values),
                        'was given together with schedule_numerators/schedule_denominators: '
                        'schedule_a and schedule_b are the first-order shorthand of the same '
                        'plant; give one form (leave the other at its default)')
        elif order > 1:
            raise ParameterError(
                'schedule_numerators', list(numerators),
                f'order {order} needs schedule_numerators and schedule_denominators '
                f'({order} coefficients per schedule interval)')
        else:
            for index, value in enumerate(b):
                if value == 0.0:
                    raise ParameterError(
                        'schedule_b', list(b),
                        f'entry {index} is 0: b must be nonzero in every interval '
                        '(the plant must be controllable)')
        for name in ('actuator_natural_frequency', 'output_disturbance_frequency',
                     'output_noise_stddev'):
            value = require_finite(name, getattr(self, name))
            if value < 0.0:
                raise ParameterError(name, value, 'must be >= 0 (0: none)')
            object.__setattr__(self, name, value)
        if self.output_disturbance_frequency > MAX_ANGULAR_FREQUENCY:
            raise ParameterError(
                'output_disturbance_frequency', self.output_disturbance_frequency,
                f'must be <= {MAX_ANGULAR_FREQUENCY:g} rad/s (w*t must stay finite)')
        if self.actuator_natural_frequency > MAX_ACTUATOR_FREQUENCY:
            raise ParameterError(
                'actuator_natural_frequency', self.actuator_natural_frequency,
                f'must be <= {MAX_ACTUATOR_FREQUENCY:g} rad/s, the range in which its exact '
                'step is tested (faster is no actuator at any sample rate: 0 means none)')
        damping = require_finite('actuator_damping_ratio', self.actuator_damping_ratio)
        if damping <= 0.0:
            raise ParameterError('actuator_damping_ratio', damping, 'must be > 0')
        if damping > MAX_ACTUATOR_DAMPING:
            raise ParameterError(
                'actuator_damping_ratio', damping,
                f'must be <= {MAX_ACTUATOR_DAMPING:g}, the range in which the exact step is '
                'tested')
        object.__setattr__(self, 'actuator_damping_ratio', damping)
        for name in ('output_disturbance_amplitude', 'input_disturbance'):
            object.__setattr__(self, name, require_finite(name, getattr(self, name)))
        for name in ('noise_seed', 'measurement_delay'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ParameterError(name, value, 'must be a whole number >= 0')
        if self.noise_seed > MAX_NOISE_SEED:
            raise ParameterError('noise_seed', self.noise_seed,
                                 f'must be <= {MAX_NOISE_SEED} (2^31 - 1: the seed takes 31 '
                                 'bits of the noise counter)')
        if self.measurement_delay > MAX_MEASUREMENT_DELAY:
            raise ParameterError('measurement_delay', self.measurement_delay,
                                 f'must be <= {MAX_MEASUREMENT_DELAY} ticks')
        dropout = require_finite('measurement_dropout', self.measurement_dropout)
        if not 0.0 <= dropout < 1.0:
            raise ParameterError('measurement_dropout', dropout, 'must be in [0, 1)')
        object.__setattr__(self, 'measurement_dropout', dropout)
        # Last, so that this error means every array is right on its own (see
        # ScheduleLengthError).
        if transfer_form:
            for name, values in (('schedule_numerators', numerators),
                                 ('schedule_denominators', denominators)):
                if len(values) != order * len(times):
                    raise ScheduleLengthError(
                        name, list(values),
                        f'must have order x len(schedule_times) = {order} x {len(times)} = '
                        f'{order * len(times)} entries ({order} per schedule interval)')
            for index in range(len(times)):
                if not any(numerators[index * order:(index + 1) * order]):
                    raise ParameterError(
                        'schedule_numerators', list(numerators),
                        f'interval {index} has a zero numerator: the plant must be '
                        'controllable in every interval')
        else:
            for name, values in (('schedule_a', a), ('schedule_b', b)):
                if len(values) != len(times):
                    raise ScheduleLengthError(
                        name, list(values),
                        f'must have as many entries as schedule_times ({len(times)})')
        object.__setattr__(self, 'schedule_times', times)
        object.__setattr__(self, 'schedule_a', a)
        object.__setattr__(self, 'schedule_b', b)
        object.__setattr__(self, 'schedule_numerators', numerators)
        object.__setattr__(self, 'schedule_denominators', denominators)

    @property
    def transfer_form(self) -> bool:
        """Return whether the plant is given as transfer functions (not the shorthand)."""
        return (self.schedule_numerators != DEFAULT_NUMERATORS
                or self.schedule_denominators != DEFAULT_DENOMINATORS)

    def transfer_functions(self) -> list[TransferFunction]:
        """
        Return the plant of each schedule interval as a transfer function.

        :return: one per entry of ``schedule_times``
        """
        if not self.transfer_form:
            return [first_order(a, b) for a, b in zip(self.schedule_a, self.schedule_b)]
        n = self.order
        return [TransferFunction(self.schedule_numerators[i * n:(i + 1) * n],
                                 self.schedule_denominators[i * n:(i + 1) * n])
                for i in range(len(self.schedule_times))]

    def first_order_schedule(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """
        Return ``(a, b)`` of each interval of a first-order plant, in whichever form given.

        :return: the ``a`` and the ``b`` of every interval
        :raises ValueError: for a plant of a higher order
        """
        if self.order != 1:
            raise ValueError(f'a plant of order {self.order} has no first-order (a, b)')
        if not self.transfer_form:
            return tuple(self.schedule_a), tuple(self.schedule_b)
        return (tuple(-d for d in self.schedule_denominators),
                tuple(self.schedule_numerators))

    def coefficients_at(self, t: float) -> tuple[float, float]:
        """
        Return ``(a, b)`` in force at time ``t`` (the first interval before time 0).

        :param t: seconds since the plant started
        :return: the first-order plant's coefficients ``(a, b)``
        :raises ValueError: for a plant of a higher order
        """
        a, b = self.first_order_schedule()
        index = schedule_index(self.schedule_times, t)
        return a[index], b[index]


def plant_steps(config: PlantConfig, keep: Optional[int] = None) -> Optional[ExactSteps]:
    """
    Return the table of exact steps of a plant above first order (None for first order).

    Each interval's observer form, behind the actuator when there is one: the state is
    ``[x_1 .. x_n, p, v]`` with ``y = x_1`` (the actuator's position and velocity last).

    :param config: the plant
    :param keep: the most steps the table keeps (None: all)
    :return: the steps, None for a first-order plant (its exact step is in closed form)
    """
    if config.order == 1:
        return None
    systems = [realization(system) for system in config.transfer_functions()]
    wn, zeta = config.actuator_natural_frequency, config.actuator_damping_ratio
    if wn > 0.0:
        actuator = (np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]]),
                    np.array([0.0, wn * wn]), np.array([1.0, 0.0]))
        systems = [series(actuator, system) for system in systems]
    return ExactSteps([(a, b) for a, b, _ in systems], keep)


def initial_state(config: PlantConfig) -> np.ndarray:
    """
    Return the plant's state at rest with the configured output: ``[y0, 0, ..., 0]``.

    :param config: the plant
    :return: ``order + 2`` values: the plant's states (``y = x_1``), the actuator's two
    """
    state = np.zeros(config.order + 2)
    state[0] = config.initial_output
    return state


class Plant:
    """
    State of the simulated plant, advanced exactly over each held-input interval.

    :param config: the plant's schedule, initial output and disturbances
    """

    def __init__(self, config: PlantConfig) -> None:
        self._config = config
        self._state = initial_state(config)
        self._memo = plant_memo()
        self._steps = plant_steps(config, KEPT_STEPS)
        self._schedule = plant_schedule(config)  # (once per configuration, not per tick)
        # the channel's history: the measurement of tick k in slot k % its length
        self._measurements = np.empty(MAX_MEASUREMENT_DELAY + 1)
        self._measured_ticks = 0

    @property
    def config(self) -> PlantConfig:
        """Return the configuration in force."""
        return self._config

    @property
    def output(self) -> float:
        """Return the current plant output ``y`` (without the measurement disturbances)."""
        return float(self._state[0])

    @property
    def state(self) -> np.ndarray:
        """Return a copy of the state ``[x_1 .. x_n, p, v]`` (``y = x_1``)."""
        return self._state.copy()

    def reconfigure(self, config: PlantConfig) -> None:
        """
        Use a new configuration from now on; the current state is kept.

        :param config: the new configuration (its ``initial_output`` applies at the next
            reset; its order must be the same)
        :raises ValueError: for another order
        """
        if config.order != self._config.order:
            raise ValueError(f'the plant is of order {self._config.order}, not {config.order}')
        self._config = config
        self._memo = plant_memo()
        self._steps = plant_steps(config, KEPT_STEPS)
        self._schedule = plant_schedule(config)  # (once per configuration, not per tick)

    def reset(self) -> None:
        """Return the output to the configured initial output, the rest to rest."""
        self._state[:] = initial_state(self._config)

    def advance(self, u: float, t_start: float, t_end: float) -> float:
        """
        Hold ``u`` over ``[t_start, t_end]`` and return the output at ``t_end``.

        :param u: the control input, held over the interval (``input_disturbance`` is added)
        :param t_start: start of the interval, seconds since the plant started
        :param t_end: end of the interval, >= ``t_start``
        :return: the plant output at ``t_end``
        :raises ValueError: if ``t_end < t_start``
        """
        if t_end < t_start:
            raise ValueError(f'interval end {t_end!r} is before its start {t_start!r}')
        # A diverging loop overflows the state to inf and NaN, which the nodes report;
        # NumPy's warning about every such operation would only repeat it on stderr.
        with np.errstate(over='ignore', invalid='ignore'):
            return self._advance(u, t_start, t_end)

    def _advance(self, u: float, t_start: float, t_end: float) -> float:
        c = self._config
        times, a, b = self._schedule
        table = _NO_STEPS if self._steps is None else \
            self._steps.ensure(times, t_start, t_end)
        self._state[0] = plant_step(
            self._memo, table, times, a, b, c.actuator_natural_frequency,
            c.actuator_damping_ratio, c.input_disturbance, self._state, u, t_start, t_end)
        return float(self._state[0])

    def channel(self, measurement: float, tick: int) -> float:
        """
        Pass a measurement through the simulated channel: delayed, and perhaps lost.

        The value published at tick ``k`` is the measurement of tick ``k - measurement_delay``
        (the initial output before that), or NaN when the channel lost it (probability
        ``measurement_dropout``): NaN keeps the lockstep protocol's one sample per tick, and
        a receiver holds its last good value and counts the loss. The channel keeps the last
        ``MAX_MEASUREMENT_DELAY`` measurements whatever the delay, so a delay changed at
        runtime goes on with the true past ones: a longer delay publishes again measurements
        already published, a shorter one skips those in between; none is ever invented.

        :param measurement: this tick's measurement
        :param tick: the tick index (from 1)
        :return: what the plant publishes
        """
        c = self._config
        self._measured_ticks += 1
        lost = c.measurement_dropout > 0.0 and \
            dropout_draw(c.noise_seed, tick) < c.measurement_dropout
        return float(channel_step(self._measurements, self._measured_ticks, measurement,
                                  c.measurement_delay, c.initial_output, lost))

    def measured(self, t: float, tick: int) -> float:
        """
        Return the output as measured at tick ``tick`` (time ``t``): with the disturbances.

        :param t: seconds since the plant started
        :param tick: the tick index (the noise sample's counter)
        :return: the measurement
        """
        c = self._config
        noise = c.output_noise_stddev * measurement_noise(c.noise_seed, tick) \
            if c.output_noise_stddev > 0.0 else 0.0
        return measure(float(self._state[0]), c.output_disturbance_amplitude,
                       c.output_disturbance_frequency, noise, t)


#: The steps table of a first-order plant: empty, never read.
_NO_STEPS = empty_table()


def require_finite_step(config: PlantConfig, rate_hz: float) -> None:
    """
    Refuse a plant whose exact step over one sample period is not finite.

    A mode that grows by more than the largest float within one period (``a/rate_hz > 709``
    for a first-order plant) cannot be simulated at that rate: every sample would be inf or
    NaN, which a consumer takes for a lost measurement (and the first-order step raises). So
    it is refused where the rate is known, as the nodes and the offline runs are configured.

    :param config: the plant
    :param rate_hz: the sample rate
    :raises ParameterError: naming the schedule's coefficients, the interval and the rule
    """
    h = seconds(period_ns(rate_hz))
    name = 'schedule_denominators' if config.transfer_form else 'schedule_a'
    values = list(config.schedule_denominators if config.transfer_form else config.schedule_a)
    steps = plant_steps(config)
    times, a, b = plant_schedule(config)
    for interval in range(len(times)):
        # (overflow is what is asked here: no warning; math.exp raises it)
        with np.errstate(over='ignore', invalid='ignore'):
            try:
                if steps is not None:  # above first order: the table's step
                    steps.add(interval, h)
                    step = steps.table[1 + interval, 2:]
                elif config.actuator_natural_frequency > 0.0:
                    step = zoh_matrices(a[interval], b[interval],
                                        config.actuator_natural_frequency,
                                        config.actuator_damping_ratio, h)
                else:
                    step = np.array(zoh_coefficients(a[interval], b[interval], h))
                finite = bool(np.all(np.isfinite(step)))
            except OverflowError:
                finite = False
        if not finite:
            raise ParameterError(
                name, values, f'interval {interval} grows beyond the largest float within one '
                f'sample period (1/rate_hz = {h:g} s): its exact step is not finite; sample '
                'faster or make the plant less unstable')


def plant_schedule(config: PlantConfig) -> tuple[tuple[float, ...], tuple[float, ...],
                                                 tuple[float, ...]]:
    """
    Return the arguments :func:`plant_step` takes for the schedule: times, ``a``, ``b``.

    :param config: the plant
    :return: ``(times, a, b)``; ``a`` and ``b`` are zeros above first order (unused there)
    """
    times = tuple(config.schedule_times)
    if config.order == 1:
        return (times, *config.first_order_schedule())
    zeros = (0.0,) * len(times)
    return times, zeros, zeros


#: Where a plant's memo says whether it keeps the scalar steps too (header row, a column the
#: memo's own header does not use): 1.0 for yes.
SCALAR_STEPS = (0, 5)


def plant_memo(scalar_steps: bool = False) -> np.ndarray:
    """
    Return an empty memo of the first-order plant's exact steps, for :func:`plant_step`.

    With the actuator a step is a 4x4 matrix exponential, which the memo always keeps.
    Without it a step is two scalar exponentials: a third of the compiled study's tick,
    which a lookup in the memo takes off (one predicted comparison:
    :mod:`~direct_str_ros.core.step_memo`), while in CPython the lookup's indexing costs
    3.8 against 1.2 us a piece for the exponentials; so only compiled code asks for it (the
    compiled offline loop). Either way the step is the same numbers. The memo is keyed by
    ``(a, b)`` and holds the steps of one plant (``wn``, damping): a plant whose
    configuration changes takes a new memo.

    :param scalar_steps: keep the steps of a plant without actuator too
    :return: the memo (steps of 12 values: the actuator's ``[Phi | Gamma]``, or ``(phi,
        gamma)`` in the first two without it)
    """
    memo = step_memo(12)
    memo[SCALAR_STEPS] = 1.0 if scalar_steps else 0.0
    return memo


def plant_step(memo: np.ndarray, steps: np.ndarray, times: Sequence[float],
               a: Sequence[float], b: Sequence[float], natural_frequency: float,
               damping: float, input_disturbance: float, state: np.ndarray, u: float,
               t_start: float, t_end: float) -> float:
    """
    Advance the plant's state over one interval, whatever its order, with or without actuator.

    :param memo: the first-order plant's memo of its steps (:func:`plant_memo`)
    :param steps: the exact steps of a plant above first order (:func:`plant_steps`, every
        step of the interval in it); an empty table for a first-order plant
    :param times: the schedule's interval start times
    :param a: the plant coefficient of each interval
    :param b: the plant input gain of each interval
    :param natural_frequency: the actuator's ``wn`` (0: no actuator dynamics)
    :param damping: the actuator's damping ratio
    :param input_disturbance: added to ``u``
    :param state: ``[x_1 .. x_n, p, v]`` (``y = x_1``; only ``y`` of a first-order plant
        without an actuator); updated in place except that ``y``, which the caller stores
    :param u: the control, held over the interval
    :param t_start: start of the interval
    :param t_end: end of the interval
    :return: ``y`` at ``t_end``
    """
    if input_disturbance != 0.0:
        u = u + input_disturbance
    if steps[0, 1] > 0.0:  # any order: the table (the actuator in series, if any)
        return advance_state(steps, times, state, u, t_start, t_end)
    if natural_frequency > 0.0:
        return advance_with_actuator(memo, times, a, b, natural_frequency, damping, state, u,
                                     t_start, t_end)
    return advance_output(memo, times, a, b, state[0], u, t_start, t_end)


def measure(y: float, amplitude: float, frequency: float, noise: float, t: float) -> float:
    """
    Return the measured output: ``y + amplitude*sin(frequency*t) + noise``.

    :param y: the plant output
    :param amplitude: the sinusoidal disturbance's amplitude (0: none)
    :param frequency: its angular frequency, rad/s
    :param noise: this tick's noise sample (already scaled)
    :param t: seconds since the plant started
    :return: the measurement
    """
    if amplitude != 0.0:
        y = y + amplitude * math.sin(frequency * t)
    if noise != 0.0:
        y = y + noise
    return y
