"""
One tick of the direct self-tuning regulator: estimate, control, actuator limits.

:func:`str_tick` is what the controller node runs at each tick with a good sample when its
``law`` is ``direct_str``, and what the offline loop runs for the same law (:func:`str_lost`
at a tick whose sample was lost): the self-tuner's step of :mod:`.direct_str` (estimate,
then ``v`` from the RST law, :func:`str_update`), the actuator's limits of
:mod:`.control_limits`, and the applied (limited) control fed back into the self-tuner's
state, the RST anti-windup form. An update that would make the estimate or the covariance
non-finite is discarded (the state before it is restored), as the MRAC's is. A plain
function over numbers and arrays (numba compiles it for the offline loop);
:class:`SelfTuningController` keeps its state for the node.

A tick without a good sample comes in two kinds. A measurement the channel lost, or one that
came late, is one sample missing while the plant went on: the history goes on with the last
good ``y`` in its place, the RST law computes the control from it, and the estimation is off
until that sample has left the filter's memory (:func:`str_lost`, on the nodes and offline
alike). A node also *holds* (``safe_control`` while an input is missing or stale, nothing
while inactive) and resumes estimates from a gain store: then the history no longer
describes the plant at all, and after a hold that followed steps of the law, and after a
resume, it is restarted from rest (:func:`str_hold`) and re-filled with the estimation off
(:func:`str_refill`). Either way the estimation waits ``StrSettings.refill`` ticks: until
the regressor's filtered samples are within :data:`~.direct_str.SETTLE_TOLERANCE` of what
the filter ``1/(A_o* A_m*)`` would have given without the gap (its memory is infinite: a
re-fill as long as the regressor alone left the restart in it, and the estimate moved by a
tenth at the first step after a hold). :func:`str_tick` runs a tick on a good sample, the
node and the offline loop alike, on the state and ``last`` (:func:`str_last`).

:class:`SelfTunerLaw` is the self-tuner as the controller node runs it (``law:
direct_str``, the law interface of :mod:`.law_interface`): a :class:`SelfTuningController`
with the part every law is configured with, its estimate on ``~/parameters``, its
covariance's health and what the gain store keeps of it (:class:`EstimateSettings`).
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping, NamedTuple, Optional, Sequence

from direct_str_ros.core.control_limits import ControlLimits, limit_control
from direct_str_ros.core.controller import (
    ADAPTED, common_config, ControllerConfig, DISCARDED, FROZEN)
from direct_str_ros.core.direct_str import (
    covariance_summary, DirectStrConfig, str_applied, str_state, str_step, StrSettings,
    StrState)
from direct_str_ros.core.law_interface import ConfigMaker, HealthCheck, LawTick, WARN
import numpy as np

#: What happened to the estimate at a tick: the MRAC's codes (core/controller.py).
__all__ = ['ADAPTED', 'DISCARDED', 'EstimateSettings', 'FROZEN', 'SelfTunerConfig',
           'SelfTunerLaw', 'SelfTuningController', 'str_hold', 'str_last', 'str_lost',
           'str_tick', 'str_update', 'StrTick']

#: The law's name, as the gain store records it.
LAW = 'direct_str'
#: A covariance whose trace is within this fraction of its bound sits at the bound (the
#: scaling makes it equal to rounding).
COVARIANCE_BOUND_TOLERANCE = 1.0e-9


class StrTick(NamedTuple):
    """What one tick of the self-tuner produced."""

    control: float
    prediction_error: float
    saturation: int
    adaptation: int


#: ``last`` (:func:`str_last`): the control published at the previous tick, the ticks with
#: the estimation off left (0: the law estimates), 1.0 once the law stepped on the signals,
#: and the ticks of a re-fill from rest left that keep the held control.
LAST_CONTROL, REFILL_LEFT, STEPPED, HELD_LEFT = range(4)


def str_last(safe_control: float) -> np.ndarray:
    """
    Return the self-tuner's ``last`` at the start: ``safe_control``, no re-fill, not stepped.

    :param safe_control: the control published before the first step
    :return: the array (updated in place by the ticks)
    """
    return np.array([float(safe_control), 0.0, 0.0, 0.0])


def held_ticks(settings: StrSettings) -> int:
    """
    Return how many of the re-fill's first ticks keep the held control.

    The RST law at ``t`` uses ``y`` and ``u`` down to ``t - n + 1`` and ``u_c`` down to
    ``t - d0 + 1``: before ``max(n, d0) - 1`` fresh samples it would compute the control from
    the rest the history was restarted at, not from the plant.

    :param settings: the self-tuner's settings
    :return: the number of ticks
    """
    return max(settings.order, settings.delay) - 1


def restart_signals(state: StrState) -> None:
    """
    Restart the signal history from rest (zeros): the estimate and the covariance stay.

    :param state: the state, updated in place
    """
    state.u[:] = 0.0
    state.y[:] = 0.0
    state.u_c[:] = 0.0
    state.u_f[:] = 0.0
    state.y_f[:] = 0.0


def str_restart(settings: StrSettings, state: StrState, last: np.ndarray) -> None:
    """
    Restart the signals from rest and re-fill them before the next estimation step.

    :param settings: the self-tuner's settings
    :param state: the state (its signals zeroed)
    :param last: ``last`` (:func:`str_last`), updated in place
    """
    restart_signals(state)
    last[STEPPED] = 0.0
    last[REFILL_LEFT] = float(settings.refill)
    last[HELD_LEFT] = float(held_ticks(settings))


def str_hold(settings: StrSettings, state: StrState, last: np.ndarray, u: float) -> None:
    """
    Record a tick without a good sample: ``u`` published, the signals restarted if stepped on.

    No sample is taken, so the signal history the law stepped on no longer describes the
    plant: it is restarted here (:func:`str_restart`) and re-filled from the next good sample
    on. A hold before the law's first step (waiting at the start) keeps the history at rest.

    :param settings: the self-tuner's settings
    :param state: the state
    :param last: ``last``, updated in place
    :param u: the control published at this tick
    """
    last[LAST_CONTROL] = u
    if last[STEPPED] != 0.0:
        str_restart(settings, state, last)


def str_tick(settings: StrSettings, limits: ControlLimits, state: StrState,
             last: np.ndarray, y: float, u_c: float, dt: float, adapt: bool) -> StrTick:
    """
    Run one tick on a good sample: a step of the law, or of the re-fill after a restart.

    :param settings: the self-tuner's settings
    :param limits: the actuator limits
    :param state: the state, updated in place
    :param last: ``last`` (:func:`str_last`), updated in place
    :param y: the measured plant output ``y(t)``
    :param u_c: the command ``u_c(t)``
    :param dt: seconds since the previous tick (for the rate limit)
    :param adapt: False to keep the estimate
    :return: see :func:`str_update` (:func:`str_refill` during the re-fill)
    """
    last[STEPPED] = 1.0
    if last[REFILL_LEFT] > 0.0:
        last[REFILL_LEFT] -= 1.0
        return str_refill(settings, limits, state, last, y, u_c, dt, _held_tick(last))
    return str_update(settings, limits, state, last, y, u_c, dt, adapt)


def _held_tick(last: np.ndarray) -> bool:
    """Tell whether a re-fill from rest still holds its control at this tick; count it."""
    if last[HELD_LEFT] > 0.0:
        last[HELD_LEFT] -= 1.0
        return True
    return False


def str_lost(settings: StrSettings, limits: ControlLimits, state: StrState,
             last: np.ndarray, u_c: float, dt: float) -> StrTick:
    """
    Run a tick whose measurement was lost (or came late): the law on the last good sample.

    The plant goes on, so the history goes on too, with the last good ``y`` in the lost
    one's place: the RST law computes this tick's control from it, as the lesson's law does
    from a held ``y`` (holding the last control instead made the loop of Example 3.7 track
    four to seven times worse and diverge at half the samples lost). That one sample is
    wrong in the filter ``1/(A_o* A_m*)``, whose memory keeps it: the estimation is off until
    it has left it (``StrSettings.refill`` ticks from this one, as after a restart). Before
    the law's first step (or the first good sample after a restart) there is no sample to
    go on from, and while a re-fill from rest still holds its control (``HELD_LEFT``) the RST
    law's history is not full: the control is held then.

    :param settings: the self-tuner's settings
    :param limits: the actuator limits
    :param state: the state, updated in place
    :param last: ``last`` (:func:`str_last`), updated in place
    :param u_c: the command ``u_c(t)``
    :param dt: seconds since the previous tick (for the rate limit)
    :return: the control, NaN for the prediction error, how it was limited, :data:`FROZEN`
    """
    if last[STEPPED] == 0.0:
        return StrTick(last[LAST_CONTROL], np.nan, 0, FROZEN)
    # a re-fill's tick on the last good y (state.y[0]); the held sample fills a place of the
    # history, so it counts towards a re-fill from rest that still holds the control
    tick = str_refill(settings, limits, state, last, state.y[0], u_c, dt, _held_tick(last))
    last[REFILL_LEFT] = float(settings.refill)
    return tick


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
    :param last: ``last`` (:func:`str_last`): its control, the previous tick's (for the rate
        limit), is updated in place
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
    u, saturation = limit_control(limits, v, last[LAST_CONTROL], dt)
    str_applied(settings, state, u)
    last[LAST_CONTROL] = u
    return StrTick(u, error, saturation, adaptation)


def str_refill(settings: StrSettings, limits: ControlLimits, state: StrState,
               last: np.ndarray, y: float, u_c: float, dt: float, hold: bool) -> StrTick:
    """
    Run one tick of the re-fill after a hold: the filters and the law, the estimation off.

    The signals advance as at any step (:func:`str_update` with ``adapt`` false), with the
    control actually applied fed back; with ``hold`` the control stays the one last
    published (the history is still too short for the RST law, see :func:`held_ticks`).

    :param settings: the self-tuner's settings
    :param limits: the actuator limits
    :param state: the self-tuner's state (its signals updated in place; the estimate and
        the covariance are not touched)
    :param last: ``last`` (:func:`str_last`): its control, the previous tick's
    :param y: the measured plant output ``y(t)``
    :param u_c: the command ``u_c(t)``
    :param dt: seconds since the previous tick (for the rate limit)
    :param hold: keep the last control instead of the law's
    :return: the control, NaN for the prediction error (no estimation: the regressor is not
        re-filled yet), how the control was limited, and :data:`FROZEN`
    """
    v, _ = str_step(settings, state, y, u_c, False)
    if hold:
        v = last[LAST_CONTROL]
    u, saturation = limit_control(limits, v, last[LAST_CONTROL], dt)
    str_applied(settings, state, u)
    last[LAST_CONTROL] = u
    return StrTick(u, np.nan, saturation, FROZEN)


class SelfTuningController:
    """
    The self-tuner's state between ticks, around :func:`str_tick` and :func:`str_lost`.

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
        # (at the start the signals are the rest the plant starts from, as offline)
        self._last = str_last(safe_control)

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
        return float(self._last[LAST_CONTROL])

    @property
    def refilling(self) -> int:
        """Return how many ticks of the signals' re-fill are left (0: the law estimates)."""
        return int(self._last[REFILL_LEFT])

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
        # the samples the estimate was learned on are not there: re-fill before estimating
        str_restart(self._settings, self._state, self._last)

    def hold(self, u: float) -> None:
        """
        Record a control published without the law: safe control, or a failed tick's.

        :func:`str_hold`: the signals are restarted (if the law stepped on them) and re-filled
        with the estimation off from the next good sample on.

        :param u: the control published
        """
        str_hold(self._settings, self._state, self._last, u)

    def lost(self, u_c: float, dt: float) -> StrTick:
        """
        Run a tick whose plant sample was lost or is late (:func:`str_lost`).

        :param u_c: the command
        :param dt: seconds since the previous tick
        :return: see :func:`str_lost`
        """
        with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
            return str_lost(self._settings, self._limits, self._state, self._last, u_c, dt)

    def update(self, y: float, u_c: float, dt: float, adapt: bool) -> StrTick:
        """
        Run one tick with fresh inputs.

        :param y: the measured plant output
        :param u_c: the command
        :param dt: seconds since the previous tick
        :param adapt: False to keep the estimate
        :return: see :func:`str_tick`
        """
        with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
            return str_tick(self._settings, self._limits, self._state, self._last, y, u_c, dt,
                            adapt)


@dataclass(frozen=True)
class EstimateSettings:
    """
    The settings a self-tuner's estimate belongs to: its structure, desired loop and period.

    The estimate is a discrete-time model (R, S, T for A_m) of one sample period, so the
    period is one of them: an estimate learned at another rate is not resumed.
    """

    sign_b: int
    str_order: int
    str_delay: int
    model_denominator_q: tuple[float, ...]
    observer_q: tuple[float, ...]
    key: str
    #: the sample period the estimate was learned at, seconds
    sample_period: float

    def document(self) -> dict[str, Any]:
        """Return the settings as stored (tuples as JSON lists, the law named)."""
        return {'law': LAW, 'sign_b': self.sign_b, 'str_order': self.str_order,
                'str_delay': self.str_delay,
                'model_denominator_q': [float(v) for v in self.model_denominator_q],
                'observer_q': [float(v) for v in self.observer_q], 'key': self.key,
                'sample_period': float(self.sample_period)}


class SelfTunerConfig(NamedTuple):
    """The self-tuner's configuration and the part every law is configured with."""

    common: ControllerConfig
    tuner: DirectStrConfig


def self_tuner_config(make: ConfigMaker, values: Mapping[str, Any]) -> SelfTunerConfig:
    """
    Build the self-tuner's configuration from the parameter values.

    :param make: builds a configuration from the parameter values
    :param values: the parameter values
    :return: the configuration
    :raises ParameterError: naming the first value that breaks a rule
    """
    tuner = make(DirectStrConfig)
    return SelfTunerConfig(common_config(make, values), tuner)


def covariance_health(tuner: SelfTuningController) -> Optional[str]:
    """
    Say what is wrong with the self-tuner's covariance ``P``; None if nothing is.

    ``P`` must stay positive definite (rounding in the update can make its smallest
    eigenvalue 0 or negative after a huge regressor; the estimate then no longer follows the
    least squares), and a trace held at its bound means forgetting without excitation.

    :param tuner: the self-tuner
    :return: the WARN's message, or None
    """
    trace, smallest = tuner.covariance_summary()
    config = tuner.config
    bound = config.covariance_max * 2 * config.str_order
    if not (math.isfinite(trace) and math.isfinite(smallest)):
        return f'covariance not finite (trace {trace:.6g}): ~/reset restores P'
    if smallest <= 0.0:
        return (f'covariance not positive definite: smallest eigenvalue {smallest:.6g} <= 0 '
                '(rounding after a huge regressor): the estimate no longer follows the least '
                'squares; ~/reset restores P = covariance_initial I')
    if trace >= bound * (1.0 - COVARIANCE_BOUND_TOLERANCE):
        return (f'covariance at its bound: trace(P) = {trace:.6g} = covariance_max*2*str_order '
                '(forgetting without excitation: P is scaled down each tick)')
    return None


class SelfTunerLaw:
    """
    The self-tuner as the controller node runs it: the law interface around the self-tuner.

    :param config: the configuration
    :param period: the nominal sample period, seconds (the estimate's, kept with it in a gain
        store)
    """

    #: no gains, no excitation window: NaN on the lesson's topics
    gains = (math.nan, math.nan)
    excitation = math.nan

    def __init__(self, config: SelfTunerConfig, period: float) -> None:
        self.common = config.common
        self.tuner = SelfTuningController(config.tuner, config.common.limits.limits(),
                                          config.common.safe_control)
        self.prediction_error = math.nan
        self._period = period  # what the estimate is a model of (the gain store keeps it)
        #: the estimate and t0 (the layout is fixed at start: str_order is read-only)
        self.estimate_names = (*config.tuner.parameter_names, 't0')

    @property
    def parameters(self) -> np.ndarray:
        """Return a copy of the estimate ``[r0, ..., s0, ...]``."""
        return self.tuner.parameters

    @property
    def covariance(self) -> np.ndarray:
        """Return a copy of the covariance ``P``."""
        return self.tuner.covariance

    @property
    def last_control(self) -> float:
        """Return the last control published."""
        return self.tuner.last_control

    def reconfigure(self, config: SelfTunerConfig, period: float) -> None:
        """
        Use new settings (the estimate, the covariance and the signals' past are kept).

        :param config: the new configuration
        :param period: the nominal sample period, seconds (the node refuses a new one while
            the self-tuner runs: ``ControlLaw.learns_at_one_rate``)
        """
        self.common = config.common
        self._period = period
        self.tuner.reconfigure(config.tuner, config.common.limits.limits())

    def tick(self, y: float, r: float, y_m: float, dt: float, fresh: bool,
             new_sample: bool) -> LawTick:
        """
        Run one tick: a step of the self-tuner on a new plant sample, else :func:`str_lost`.

        :param y: the measured plant output
        :param r: the command ``u_c``
        :param y_m: unused (the desired response is in the self-tuner's design)
        :param dt: seconds since the previous tick
        :param fresh: unused (``new_sample`` says whether the self-tuner steps)
        :param new_sample: whether a good plant sample arrived for this tick (it estimates on
            each new plant sample, never on a held one: without one the law goes on from the
            last good sample, the estimation paused)
        :return: the control, how it was limited, the adaptation and the prediction error
        """
        if not new_sample:  # lost or late: the law on the last good sample, no estimation
            tick = self.tuner.lost(r, dt)
            self.prediction_error = math.nan
            return LawTick(tick.control, tick.saturation, FROZEN, math.nan)
        tick = self.tuner.update(y, r, dt, self.common.law.adapt)
        self.prediction_error = tick.prediction_error
        return LawTick(tick.control, tick.saturation, tick.adaptation, tick.prediction_error)

    def hold(self, u: float) -> None:
        """
        Record a control published without the law (no estimation this tick).

        :param u: the control published
        """
        self.tuner.hold(u)
        self.prediction_error = math.nan

    def reset(self) -> str:
        """
        Return the estimate and the covariance to their initial values.

        :return: what they are now, for ``~/reset``
        """
        self.tuner.reset()
        config = self.tuner.config
        return (f'estimate reset to initial_parameters {list(config.initial_parameters)}, '
                f'P = {config.covariance_initial:g} I')

    def estimate_values(self) -> list[float]:
        """Return the estimate and ``t0``, for ``~/parameters``."""
        return [*map(float, self.tuner.parameters), self.tuner.config.t0]

    def watched(self) -> list[tuple[str, float]]:
        """Return the estimate, by name, for the divergence watch."""
        return list(zip(self.tuner.config.parameter_names, map(float, self.tuner.parameters)))

    def frozen_at(self) -> str:
        """Say what adaptation is frozen at: the estimate."""
        return f'the estimate {[round(float(v), 6) for v in self.tuner.parameters]}'

    def key_values(self) -> list[tuple[str, str]]:
        """
        Return the estimate, t0, the prediction error, the covariance's summary, the re-fill.

        :return: the key-values (``refill_ticks_left``: the ticks before the estimation runs
            again after a restart or a lost sample, 0 while it runs)
        """
        tuner = self.tuner
        trace, smallest = tuner.covariance_summary()
        estimates = [(name, f'{value:.6g}') for name, value in zip(
            tuner.config.parameter_names, tuner.parameters)]
        return [*estimates, ('t0', f'{tuner.config.t0:.6g}'),
                ('prediction_error', f'{self.prediction_error:.6g}'),
                ('covariance_trace', f'{trace:.6g}'),
                ('covariance_min_eigenvalue', f'{smallest:.6g}'),
                ('refill_ticks_left', str(tuner.refilling))]

    def health(self, active: bool, running: bool, error: float,
               period: float) -> list[HealthCheck]:
        """
        Check the covariance (:func:`covariance_health`), in any state.

        :param active: unused
        :param running: unused
        :param error: unused
        :param period: unused
        :return: the WARN ``covariance``, if it has a problem
        """
        health = covariance_health(self.tuner)
        return [] if health is None else [HealthCheck('covariance', WARN, health)]

    def store_settings(self, key: str) -> EstimateSettings:
        """
        Return the settings the estimate belongs to: its structure, desired loop and period.

        :param key: the user's ``gain_store_key``
        :return: the settings
        """
        config = self.tuner.config
        return EstimateSettings(config.sign_b, config.str_order, config.str_delay,
                                tuple(config.model_denominator_q), tuple(config.observer_q),
                                key, self._period)

    def learned(self) -> tuple[np.ndarray, np.ndarray]:
        """Return what the gain store saves: the estimate and its covariance."""
        return self.tuner.parameters, self.tuner.covariance

    def resume(self, values: Sequence[np.ndarray]) -> str:
        """
        Resume a stored estimate and covariance (the signals re-filled before estimating).

        :param values: ``(parameters, covariance)``
        :return: what was resumed, for the log
        """
        self.tuner.restore(*values)
        parameters = ', '.join(f'{name} = {value:.9g}' for name, value in zip(
            self.tuner.config.parameter_names, values[0]))
        return (f'the estimate {parameters} and its covariance (trace '
                f'{float(values[1].trace()):.9g})')
