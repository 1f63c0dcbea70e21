"""
The stable reference model that the plant should follow, of any order.

A model of order ``n`` is its transfer function from the command ``r`` to ``y_m``, written as
in :mod:`~direct_str_ros.core.transfer_function`: ``numerator = [c_1, ..., c_n]`` (highest
power of ``s`` first, leading zeros for a relative degree above one) over the monic
``s^n + d_1 s^(n-1) + ... + d_n``, ``denominator = [d_1, ..., d_n]``. The lesson's
``dy_m/dt = a_m*y_m + b_m*r`` is the first-order shorthand: ``numerator = [b_m]``,
``denominator = [-a_m]``. The transfer-function form is in force when ``numerator`` or
``denominator`` differs from its default; ``a_m`` and ``b_m`` must then keep theirs (one
model is given once). Every pole must lie in the open left half plane.

A first-order model is advanced by the closed-form exact step
(:func:`~direct_str_ros.core.discretization.zoh_step`), a higher order by the exact
zero-order-hold steps of its observer canonical form (:mod:`~direct_str_ros.core.exact_steps`),
whose first state is the output: ``y_m = x_1``.

The discrete form is the direct self-tuner's desired response ``y_m = A_m(1) q^-d0 / A_m*
r`` (static gain 1), given by ``discrete_denominator = [a_m1, ..., a_mn]``, the monic
``A_m = q^n + a_m1 q^(n-1) + ... + a_mn`` (every root strictly inside the unit circle), and
``discrete_delay = d0``. In the command's time, ``r(k)`` being the sample the reference
generator publishes at tick ``k``::

    y_m(k) = A_m(1) r(k - d0) - a_m1 y_m(k - 1) - ... - a_mn y_m(k - n)

The model runs one step per tick, so it is meant for the node's own sample period (the
self-tuner's). The reference edge carries one sample of delay (docs/timing.md): the sample
the model takes at tick ``k`` is ``r(k - 1)``, so it delays that sample by ``d0 - 1`` more
ticks itself (:func:`discrete_model_step`). Then ``y_m`` is the response the self-tuner
with ``str_delay = d0`` aims at, with either trigger of the controller: its control of tick
``k`` acts on the plant output of tick ``k + 1``, and a timer's sample of delay is one of the
``d0`` the self-tuner is designed for.

:func:`model_step` steps every form; it is a plain function, so the node and the offline loop
(compiled with numba or not) share it. No rclpy.
"""

from dataclasses import dataclass
import numbers
from typing import Optional, Sequence

from direct_str_ros.core.discretization import zoh_step
from direct_str_ros.core.exact_steps import (
    empty_table, ExactSteps, find_step, KEPT_STEPS, step_state)
from direct_str_ros.core.transfer_function import check_stable, realization, TransferFunction
from direct_str_ros.core.validation import (
    ParameterError, require_finite, require_finite_sequence)
import numpy as np

#: The shorthand's defaults: the model ``1.5 / (s + 1.5)``, unit DC gain.
DEFAULT_A_M = -1.5
DEFAULT_B_M = 1.5
#: The transfer-function form's defaults: the same model (while both are left at these,
#: ``a_m`` and ``b_m`` are in force).
DEFAULT_NUMERATOR = (1.5,)
DEFAULT_DENOMINATOR = (1.5,)
#: The highest order accepted: the stability check takes the roots of the denominator,
#: which grow ill-conditioned with the degree, and no reference model needs more.
MAX_ORDER = 20
#: The longest delay of the discrete form, as the self-tuner's ``str_delay``.
MAX_DELAY = 10


@dataclass(frozen=True)
class ReferenceModelConfig:
    """
    Configuration of the reference model; field names are its node's parameter names.

    Either ``a_m`` and ``b_m`` (first order) or ``order``, ``numerator`` and ``denominator``
    (any order) give the continuous model; :meth:`transfer_function` returns it whichever form
    was used. ``discrete_denominator`` and ``discrete_delay`` give the discrete one instead
    (:attr:`discrete`; empty: the continuous model is in force).
    """

    a_m: float = DEFAULT_A_M
    b_m: float = DEFAULT_B_M
    initial_output: float = 0.0
    order: int = 1
    numerator: Sequence[float] = DEFAULT_NUMERATOR
    denominator: Sequence[float] = DEFAULT_DENOMINATOR
    discrete_denominator: Sequence[float] = ()
    discrete_delay: int = 1

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        order = self.order
        if isinstance(order, bool) or not isinstance(order, numbers.Integral) or \
                not 1 <= order <= MAX_ORDER:
            raise ParameterError('order', order,
                                 f'must be a whole number, 1 <= order <= {MAX_ORDER}')
        order = int(order)
        object.__setattr__(self, 'order', order)
        numerator = require_finite_sequence('numerator', _sequence('numerator', self.numerator))
        denominator = require_finite_sequence(
            'denominator', _sequence('denominator', self.denominator))
        object.__setattr__(self, 'numerator', numerator)
        object.__setattr__(self, 'denominator', denominator)
        a_m = require_finite('a_m', self.a_m)
        b_m = require_finite('b_m', self.b_m)
        object.__setattr__(self, 'a_m', a_m)
        object.__setattr__(self, 'b_m', b_m)
        object.__setattr__(
            self, 'initial_output', require_finite('initial_output', self.initial_output))
        self._check_discrete()
        if self.discrete:
            return
        if self.transfer_function_given:
            self._check_transfer_function()
            return
        if order > 1:
            raise ParameterError(
                'order', order, f'needs the transfer-function form: numerator and '
                f'denominator of {order} coefficients each (a_m and b_m are only the '
                'first-order shorthand)')
        if a_m >= 0.0:
            raise ParameterError(
                'a_m', self.a_m, 'must be < 0 (the reference model must be stable)')
        if b_m == 0.0:
            raise ParameterError('b_m', self.b_m, 'must be nonzero: the command would have '
                                 'no effect on the model')

    def _check_discrete(self) -> None:
        delay = self.discrete_delay
        if isinstance(delay, bool) or not isinstance(delay, numbers.Integral) or \
                not 1 <= delay <= MAX_DELAY:
            raise ParameterError('discrete_delay', delay,
                                 f'must be a whole number, 1 <= discrete_delay <= {MAX_DELAY}')
        object.__setattr__(self, 'discrete_delay', int(delay))
        coefficients = require_finite_sequence(
            'discrete_denominator', _sequence('discrete_denominator', self.discrete_denominator))
        object.__setattr__(self, 'discrete_denominator', coefficients)
        if not coefficients:
            if delay != 1:
                raise ParameterError(
                    'discrete_delay', delay, 'must keep its default 1 while '
                    'discrete_denominator is not given (the continuous model has no delay)')
            return
        if len(coefficients) > MAX_ORDER:
            raise ParameterError('discrete_denominator', list(coefficients),
                                 f'must have 1 to {MAX_ORDER} coefficients [a_m1, ..., a_mn]')
        roots = np.roots(np.concatenate([[1.0], coefficients]))
        if np.any(np.abs(roots) >= 1.0):
            shown = ', '.join(f'{root:.6g}' for root in np.round(roots, 6))
            raise ParameterError(
                'discrete_denominator', list(coefficients), 'must be stable: every root of '
                'q^n + a_m1 q^(n-1) + ... + a_mn strictly inside the unit circle (roots '
                f'{shown}, magnitudes {", ".join(f"{m:.6g}" for m in np.abs(roots))})')
        for name, default in (('a_m', DEFAULT_A_M), ('b_m', DEFAULT_B_M), ('order', 1),
                              ('numerator', DEFAULT_NUMERATOR),
                              ('denominator', DEFAULT_DENOMINATOR)):
            value = getattr(self, name)
            if (tuple(value) if isinstance(value, tuple) else value) != default:
                shown = list(value) if isinstance(value, tuple) else value
                raise ParameterError(
                    name, shown, f'must keep its default {_shown(default)} when '
                    'discrete_denominator is given: the discrete model is then in force and '
                    'the continuous one is not used; give the model one way')

    @property
    def discrete(self) -> bool:
        """Return whether the discrete form (``discrete_denominator``) gives the model."""
        return len(self.discrete_denominator) > 0

    def state_size(self) -> int:
        """
        Return the length of the model's state.

        :return: ``order`` for the continuous model; ``n + d0 - 1`` for the discrete one
            (its last ``n`` outputs and the ``d0 - 1`` samples it still delays)
        """
        if self.discrete:
            return len(self.discrete_denominator) + self.discrete_delay - 1
        return self.order

    def _check_transfer_function(self) -> None:
        for name, value, default in (('a_m', self.a_m, DEFAULT_A_M),
                                     ('b_m', self.b_m, DEFAULT_B_M)):
            if value != default:
                raise ParameterError(
                    name, value, f'must keep its default {default:g} when numerator or '
                    'denominator is given: both forms were given (a_m and b_m are the '
                    'first-order shorthand for numerator = [b_m], denominator = [-a_m]); '
                    'give the model one way')
        order = self.order
        if len(self.numerator) != order:
            raise ParameterError(
                'numerator', list(self.numerator), f'must have order = {order} '
                'coefficients, highest power of s first (leading zeros for a relative '
                'degree above one)')
        if len(self.denominator) != order:
            raise ParameterError(
                'denominator', list(self.denominator), f'must have order = {order} '
                f'coefficients: d_1 ... d_{order} of the monic s^{order} + d_1 s^{order - 1} '
                f'+ ... + d_{order}, without its leading 1')
        if all(value == 0.0 for value in self.numerator):
            raise ParameterError('numerator', list(self.numerator), 'must not be all zero: '
                                 'the command would have no effect on the model')
        check_stable('denominator', self.transfer_function())

    @property
    def transfer_function_given(self) -> bool:
        """Return whether ``numerator`` and ``denominator`` (not ``a_m``, ``b_m``) give it."""
        return tuple(self.numerator) != DEFAULT_NUMERATOR or \
            tuple(self.denominator) != DEFAULT_DENOMINATOR

    def transfer_function(self) -> TransferFunction:
        """
        Return the model in force as a transfer function, whichever form gave it.

        :return: ``numerator / denominator``, or ``b_m / (s - a_m)``
        """
        if self.transfer_function_given:
            return TransferFunction(self.numerator, self.denominator)
        return TransferFunction((self.b_m,), (-self.a_m,))

    def first_order(self) -> tuple[float, float]:
        """
        Return ``(a_m, b_m)`` in force of a first-order model, whichever form gave it.

        :return: ``(a_m, b_m)``, or ``(-denominator[0], numerator[0])``
        :raises ValueError: if the order is above 1, or the discrete model is in force
        """
        if self.discrete:
            raise ValueError('the discrete reference model has no continuous first-order '
                             'coefficients (a_m, b_m)')
        if self.order != 1:
            raise ValueError(f'a reference model of order {self.order} has no first-order '
                             'coefficients (a_m, b_m)')
        if self.transfer_function_given:
            return -self.denominator[0], self.numerator[0]
        return self.a_m, self.b_m


def _shown(default: object) -> str:
    return str(list(default)) if isinstance(default, tuple) else f'{default:g}'


def _sequence(name: str, values: Sequence[float]) -> Sequence[float]:
    if isinstance(values, (str, bytes)) or not hasattr(values, '__iter__'):
        raise ParameterError(name, values, 'must be an array of numbers')
    return values


def discrete_coefficients(config: ReferenceModelConfig) -> np.ndarray:
    """
    Return the discrete model's coefficients as :func:`model_step` takes them.

    :param config: the model
    :return: ``[A_m(1), a_m1, ..., a_mn]``; empty for the continuous model
    """
    if not config.discrete:
        return np.zeros(0)
    coefficients = np.asarray(config.discrete_denominator, dtype=float)
    return np.concatenate([[1.0 + float(np.sum(coefficients))], coefficients])


def discrete_model_step(coefficients: np.ndarray, state: np.ndarray, r: float) -> float:
    """
    Run one tick of the discrete model; update its state in place.

    ``y_m(k) = A_m(1) w(k - d0 + 1) - a_m1 y_m(k - 1) - ... - a_mn y_m(k - n)`` for the sample
    ``w(k)`` taken at tick ``k`` (the command of tick ``k - 1``: with the reference edge's
    sample of delay, ``A_m(1) q^-d0 / A_m*`` of the command). A plain function (the offline
    loop compiles it with numba).

    :param coefficients: ``[A_m(1), a_m1, ..., a_mn]`` (:func:`discrete_coefficients`)
    :param state: ``[y_m(k-1), ..., y_m(k-n), w(k-1), ..., w(k-d0+1)]`` (updated in place:
        the same for ``k + 1``)
    :param r: the sample ``w(k)``
    :return: ``y_m(k)``, also ``state[0]`` afterwards
    """
    n = coefficients.shape[0] - 1
    lag = state.shape[0] - n  # d0 - 1: the samples still delayed
    delayed = r
    if lag > 0:
        delayed = state[n + lag - 1]
        for i in range(n + lag - 1, n, -1):
            state[i] = state[i - 1]
        state[n] = r
    y_m = coefficients[0] * delayed
    for i in range(n):
        y_m -= coefficients[1 + i] * state[i]
    for i in range(n - 1, 0, -1):
        state[i] = state[i - 1]
    state[0] = y_m
    return y_m


def model_step(a_m: float, b_m: float, table: np.ndarray, discrete: np.ndarray,
               state: np.ndarray, r: float, h: float) -> float:
    """
    Advance the model's state in place by one tick: ``h`` seconds with the command ``r`` held.

    A non-empty ``discrete`` means the discrete model: one step of
    :func:`discrete_model_step`, whatever ``h``. Otherwise an empty table
    (:func:`~direct_str_ros.core.exact_steps.empty_table` with ``m = 0``) means a first-order
    model: ``state[0]`` is advanced by ``zoh_step(a_m, b_m, ...)``; and a table's step of
    ``h`` (interval 0) advances the observer-form state of a higher order (``a_m``, ``b_m``
    then not read). A plain function (the offline loop compiles it with numba).

    :param a_m: the first-order model's pole
    :param b_m: the first-order model's input gain
    :param table: the model's exact steps (:func:`model_steps`), or an empty table
    :param discrete: the discrete model's coefficients (:func:`discrete_coefficients`), empty
        for the continuous model
    :param state: the model's state (:func:`initial_state`), updated in place
    :param r: the command, held over the step
    :param h: the step length, seconds, >= 0
    :return: the model output ``y_m = state[0]`` at the end of the step (NaN if the table
        lacks the step of ``h``)
    """
    if discrete.shape[0] > 0:
        return discrete_model_step(discrete, state, r)
    if int(table[0, 1]) == 0:
        state[0] = zoh_step(a_m, b_m, state[0], r, h)
        return state[0]
    return step_state(table, 0, state, r, h)


def model_steps(config: ReferenceModelConfig,
                keep: Optional[int] = None) -> Optional[ExactSteps]:
    """
    Return the table of exact steps of a model above first order.

    :param config: the model
    :param keep: the most steps the table keeps (None: all)
    :return: the steps of its observer canonical form (one schedule interval), None for
        order 1 and for the discrete model (:func:`model_step` then takes an empty table)
    """
    if config.order == 1 or config.discrete:
        return None
    a, b, _ = realization(config.transfer_function())
    return ExactSteps([(a, b)], keep)


def initial_state(config: ReferenceModelConfig) -> np.ndarray:
    """
    Return the model's state at start: ``initial_output`` in ``x_1 = y_m``, zeros after it.

    For the discrete model ``y_m(0) = initial_output``, the earlier outputs and the delayed
    commands zero.

    :param config: the model
    :return: an array of :meth:`~ReferenceModelConfig.state_size` values
    """
    state = np.zeros(config.state_size())
    state[0] = config.initial_output
    return state


#: The table a first-order model is stepped with: empty.
_FIRST_ORDER = empty_table(0, rows=0)


class ReferenceModel:
    """
    State of the reference model, advanced exactly with the command held over each step.

    :param config: the model's coefficients and initial output
    """

    def __init__(self, config: ReferenceModelConfig) -> None:
        self._state = initial_state(config)
        self._configure(config)

    def _configure(self, config: ReferenceModelConfig) -> None:
        self._config = config
        self._steps = model_steps(config, KEPT_STEPS)
        self._discrete = discrete_coefficients(config)
        self._coefficients = config.first_order() if config.order == 1 and \
            not config.discrete else (0.0, 0.0)

    @property
    def config(self) -> ReferenceModelConfig:
        """Return the configuration in force."""
        return self._config

    @property
    def output(self) -> float:
        """Return the current model output ``y_m``."""
        return float(self._state[0])

    @property
    def state(self) -> np.ndarray:
        """Return a copy of the observer-form state vector, ``y_m`` first."""
        return self._state.copy()

    def check_change(self, config: ReferenceModelConfig) -> None:
        """
        Raise :class:`ParameterError` if ``config`` cannot replace the one in force at runtime.

        The state's layout is fixed at start: the form (continuous or discrete) and, of the
        discrete model, its order (the length of ``discrete_denominator``) and delay.

        :param config: the proposed configuration
        :raises ParameterError: naming the parameter and the rule
        """
        old = self._config
        if config.discrete != old.discrete or \
                len(config.discrete_denominator) != len(old.discrete_denominator):
            raise ParameterError(
                'discrete_denominator', list(config.discrete_denominator),
                f'must keep its length {len(old.discrete_denominator)} at runtime (fixed at '
                "start with the model's state; 0: the continuous model); only its "
                'coefficients may change')
        if config.discrete_delay != old.discrete_delay:
            raise ParameterError('discrete_delay', config.discrete_delay,
                                 f'is fixed at start ({old.discrete_delay})')

    def reconfigure(self, config: ReferenceModelConfig) -> None:
        """
        Use new coefficients from now on; the current state is kept.

        The observer form's first state is the output, so ``y_m`` goes on continuously; the
        discrete model keeps its past outputs and delayed commands.

        :param config: the new configuration (its ``initial_output`` applies at the next reset)
        :raises ValueError: if its order differs (the order is fixed at start), or
            :meth:`check_change` refuses it
        """
        if config.order != self._config.order:
            raise ValueError(f'the order cannot change at runtime ({self._config.order} '
                             f'to {config.order})')
        self.check_change(config)
        self._configure(config)

    def reset(self) -> None:
        """Return the state to the configured initial output (and zeros after it)."""
        self._state = initial_state(self._config)

    def advance(self, r: float, h: float) -> float:
        """
        Hold the command ``r`` for ``h`` seconds and return the new model output.

        The discrete model runs one step whatever ``h`` (one step per tick).

        :param r: the reference command, held over the step
        :param h: the step length in seconds, >= 0
        :return: the model output at the end of the step
        :raises ValueError: if ``h < 0`` (a continuous model above first order)
        """
        steps = self._steps
        if steps is None:
            table = _FIRST_ORDER
        else:
            if h < 0.0:
                raise ValueError('the step length h must be >= 0')
            if not find_step(steps.table, 0, h):
                steps.add(0, h)
            table = steps.table
        a_m, b_m = self._coefficients
        return float(model_step(a_m, b_m, table, self._discrete, self._state, r, h))
