"""
One tick of the adaptive controller: control, actuator limits, excitation, adaptation.

:func:`controller_tick` is the tick for a regressor ``phi`` of any length ``p``: compute the
control ``theta^T phi`` from the current gains, limit it (:mod:`.control_limits`), update
the excitation window (:mod:`.excitation`), and adapt the gains (:mod:`.adaptive_law`)
unless adaptation is frozen. :func:`controller_update` is the lesson's case,
``phi = [y, r]``: the sequence the controller node runs at every tick with fresh inputs and
the offline loop runs at every tick after the first. Plain functions over numbers and NumPy
arrays (numba compiles them for the offline loop); :class:`AdaptiveController` keeps their
state for the node, and is the lesson's law as the node runs it (the law interface of
:mod:`.law_interface`); :func:`common_config` builds the part every law is configured with.
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping, NamedTuple, Optional, Sequence

from direct_str_ros.core.adaptive_law import (
    AdaptiveLawConfig, control, EULER_LEAKAGE_LIMIT, integrate_gains, LawSettings,
    require_stable_leakage)
from direct_str_ros.core.control_limits import ControlLimits, ControlLimitsConfig, limit_control
from direct_str_ros.core.excitation import excitation_buffers, excitation_update
from direct_str_ros.core.law_interface import (
    ADAPTED, ConfigMaker, DISCARDED, FROZEN, HealthCheck, LawTick, WARN)
from direct_str_ros.core.validation import ParameterError, require_finite, require_positive
import numpy as np

#: The controller's state array is ``[theta_0 .. theta_(p-1), last published control]``:
#: the gains first (``[k_y, k_r]`` for the lesson), the control last.
LAST_CONTROL = -1
#: What happened to the gains at a tick (the ``adaptation`` returned by the update): the
#: law interface's codes (core/law_interface.py).
__all__ = ['ADAPTED', 'AdaptiveController', 'common_config', 'ControllerConfig',
           'controller_tick', 'controller_update', 'DISCARDED', 'ExcitationConfig',
           'ExcitationSettings', 'FROZEN', 'GainSettings', 'LAST_CONTROL',
           'MAX_EXCITATION_WINDOW_TICKS', 'require_window_ticks', 'unstable_leakage']

#: The most ticks the excitation window keeps (a regressor per tick: 16 MB for the lesson's
#: two gains; 2000 s at the study's 500 Hz).
MAX_EXCITATION_WINDOW_TICKS = 1_000_000


class ExcitationSettings(NamedTuple):
    """Persistence-of-excitation settings as plain numbers."""

    threshold: float
    #: 1.0 to freeze adaptation while the excitation is below the threshold, else 0.0
    freeze_below: float
    #: 1.0 to measure the window's excitation at every tick (the node reports it); 0.0 to
    #: measure it only where ``freeze_below`` needs it (the offline loop reports none)
    monitor: float = 1.0


@dataclass(frozen=True)
class ExcitationConfig:
    """Configuration of the excitation monitor; field names are the controller's parameters."""

    excitation_window: float = 5.0
    #: the lesson's sine keeps the excitation near 1e-3 (identification over about
    #: 1/(gamma*excitation), minutes); a constant command drives it to 0
    excitation_threshold: float = 1.0e-4
    freeze_on_low_excitation: bool = False

    def __post_init__(self) -> None:
        """Check every rule; raise :class:`ParameterError` naming the first one broken."""
        object.__setattr__(self, 'excitation_window',
                           require_positive('excitation_window', self.excitation_window))
        threshold = require_finite('excitation_threshold', self.excitation_threshold)
        if threshold < 0.0:
            raise ParameterError('excitation_threshold', threshold, 'must be >= 0')
        object.__setattr__(self, 'excitation_threshold', threshold)

    def window_ticks(self, period: float) -> int:
        """
        Return the window's length in ticks of ``period`` seconds.

        :param period: the sample period, seconds
        :return: ``round(excitation_window / period)``, at least 1
        """
        return max(1, round(self.excitation_window / period))

    def settings(self, monitor: bool = True) -> ExcitationSettings:
        """
        Return the settings as plain numbers.

        :param monitor: measure the excitation at every tick; False: only where the freeze
            needs it (a tick then returns NaN as its excitation)
        :return: the settings
        """
        return ExcitationSettings(self.excitation_threshold,
                                  1.0 if self.freeze_on_low_excitation else 0.0,
                                  1.0 if monitor else 0.0)

    def buffers(self, period: float, monitor: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the excitation window's ring buffer and running state for ``period``.

        :param period: the sample period, seconds
        :param monitor: as for :meth:`settings`: False and no freeze leave the window unused,
            so its ring has one row, whatever the window's length
        :return: ``excitation_buffers`` of the window's ticks
        """
        used = monitor or self.freeze_on_low_excitation
        return excitation_buffers(self.window_ticks(period) if used else 1)


def controller_tick(law: LawSettings, limits: ControlLimits, excitation: ExcitationSettings,
                    state: np.ndarray, ring: np.ndarray, window: np.ndarray,
                    phi: Sequence[float], e: float, dt: float,
                    adapt: bool) -> tuple[float, int, int, float]:
    """
    Run one controller tick with a fresh regressor of any length; update ``state`` in place.

    :param law: the adaptation settings (``gamma``, ``low``, ``high`` of ``p`` entries)
    :param limits: the actuator limits
    :param excitation: the excitation settings
    :param state: ``[theta_0 .. theta_(p-1), last published control]``
    :param ring: the excitation window's ring buffer (``excitation_buffers(ticks, p)``)
    :param window: the excitation window's running state
    :param phi: the regressor, ``p`` entries (an array, or a tuple of floats)
    :param e: the tracking error ``y - y_m``
    :param dt: the integration step, seconds
    :param adapt: False to keep the gains (adaptation frozen)
    :return: ``(u, saturation, adaptation, excitation)``: the limited control, how it was
        limited, :data:`ADAPTED`, :data:`FROZEN` or :data:`DISCARDED`, and the excitation of
        the window (NaN where the settings measure it only for the freeze, and no freeze)
    """
    theta = state[:state.shape[0] - 1]
    u, saturation = limit_control(limits, control(theta, phi), float(state[LAST_CONTROL]), dt)
    freeze = excitation.freeze_below > 0.0
    # (13% of the compiled offline loop's tick, where nobody reads it: docs/performance.md)
    level = excitation_update(ring, window, phi, dt) \
        if freeze or excitation.monitor > 0.0 else math.nan
    adaptation = FROZEN
    if adapt and not (freeze and level < excitation.threshold):
        finite = integrate_gains(law, theta, phi, e, dt, saturation)
        adaptation = ADAPTED if finite else DISCARDED
    state[LAST_CONTROL] = u
    return u, saturation, adaptation, level


def controller_update(law: LawSettings, limits: ControlLimits, excitation: ExcitationSettings,
                      state: np.ndarray, ring: np.ndarray, window: np.ndarray, y: float,
                      r: float, y_m: float, dt: float,
                      adapt: bool) -> tuple[float, float, int, int, float]:
    """
    Run one tick of the lesson's controller, ``phi = [y, r]``; update ``state`` in place.

    :param law: the adaptation settings
    :param limits: the actuator limits
    :param excitation: the excitation settings
    :param state: ``[k_y, k_r, last published control]``
    :param ring: the excitation window's ring buffer
    :param window: the excitation window's running state
    :param y: the measured plant output
    :param r: the reference command
    :param y_m: the reference-model output
    :param dt: the integration step, seconds
    :param adapt: False to keep the gains (adaptation frozen by the operator)
    :return: ``(u, e, saturation, adaptation, excitation)``: the limited control, the
        tracking error, how the control was limited, :data:`ADAPTED`, :data:`FROZEN` or
        :data:`DISCARDED`, and the excitation of the window
    """
    e = y - y_m
    u, saturation, adaptation, level = controller_tick(
        law, limits, excitation, state, ring, window, (y, r), e, dt, adapt)
    return u, e, saturation, adaptation, level


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the adaptive controller's equations need."""

    law: AdaptiveLawConfig = AdaptiveLawConfig()
    limits: ControlLimitsConfig = ControlLimitsConfig()
    excitation: ExcitationConfig = ExcitationConfig()
    safe_control: float = 0.0

    def __post_init__(self) -> None:
        """Check the rules across the parts; raise :class:`ParameterError` if one is broken."""
        object.__setattr__(self, 'safe_control', require_finite('safe_control',
                                                                self.safe_control))
        self.limits.bounds(self.safe_control)


def require_window_ticks(config: 'ExcitationConfig', rate_hz: float) -> None:
    """
    Refuse an excitation window of more ticks at ``rate_hz`` than the monitor keeps.

    :param config: the excitation monitor's configuration
    :param rate_hz: the sample rate (one that is not > 0 is left to the rate's own rule)
    :raises ParameterError: naming ``excitation_window`` and the longest window at that rate
    """
    if rate_hz > 0.0 and config.window_ticks(1.0 / rate_hz) > MAX_EXCITATION_WINDOW_TICKS:
        raise ParameterError(
            'excitation_window', config.excitation_window,
            f'must be at most {MAX_EXCITATION_WINDOW_TICKS} ticks long: '
            f'{MAX_EXCITATION_WINDOW_TICKS / rate_hz:g} s at rate_hz = {rate_hz:g} (the window '
            "keeps every tick's regressor)")


def common_config(make: ConfigMaker, values: Mapping[str, Any]) -> ControllerConfig:
    """
    Build the part every law is configured with: the actuator limits, ``safe_control``, ``adapt``.

    The lesson's law's parameters are declared with either law, and checked with either.

    :param make: builds a configuration from the parameter values
    :param values: the parameter values (``rate_hz`` for the leakage's rule)
    :return: the configuration
    :raises ParameterError: naming the first value that breaks a rule
    """
    law = make(AdaptiveLawConfig)
    limits = make(ControlLimitsConfig)
    excitation = make(ExcitationConfig)
    require_stable_leakage(law, values['rate_hz'])
    require_window_ticks(excitation, values['rate_hz'])
    return make(ControllerConfig, law=law, limits=limits, excitation=excitation)


@dataclass(frozen=True)
class GainSettings:
    """The settings learned gains belong to (what the gain store keeps beside them)."""

    sign_b: int
    gamma_y: float
    gamma_r: float
    key: str


class AdaptiveController:
    """
    The controller's state between ticks, around :func:`controller_update`.

    It is the lesson's law (``law: mrac``) as the node runs it: the methods after
    :meth:`update` are the law interface (:class:`~.law_interface.LawController`).

    :param config: the configuration
    :param period: the nominal sample period, seconds (sets the excitation window's length)
    """

    #: the lesson's law publishes no estimate on ``~/parameters`` and has no prediction error
    estimate_names: tuple[str, ...] = ()
    prediction_error = math.nan

    def __init__(self, config: ControllerConfig, period: float) -> None:
        self._state = np.append(config.law.initial_theta(), config.safe_control)
        self.excitation = 0.0
        self.reconfigure(config, period)

    @property
    def config(self) -> ControllerConfig:
        """Return the configuration in force."""
        return self._config

    @property
    def common(self) -> ControllerConfig:
        """Return the configuration in force (it is the part every law has)."""
        return self._config

    @property
    def gains(self) -> tuple[float, float]:
        """Return the current gains ``(k_y, k_r)``."""
        return float(self._state[0]), float(self._state[1])

    @property
    def last_control(self) -> float:
        """Return the last control published."""
        return float(self._state[LAST_CONTROL])

    def reconfigure(self, config: ControllerConfig, period: float) -> None:
        """
        Use new settings; the gains are kept (clamped into a new gain box).

        :param config: the new configuration
        :param period: the nominal sample period, seconds
        """
        self._config = config
        self._law = config.law.settings()
        self._limits = config.limits.limits()
        self._excitation = config.excitation.settings()
        self._set_theta(self._state[:LAST_CONTROL])
        ticks = config.excitation.window_ticks(period)
        if getattr(self, '_ring', None) is None or self._ring.shape[0] != ticks:
            self._ring, self._window = config.excitation.buffers(period)

    def reset(self) -> str:
        """
        Return the gains to the configured initial gains.

        :return: what they are now, for ``~/reset``
        """
        self._set_theta(self._config.law.initial_theta())
        gain_y, gain_r = self.gains
        return f'gains reset to k_y = {gain_y:g}, k_r = {gain_r:g}'

    def set_gains(self, gain_y: float, gain_r: float) -> None:
        """
        Set the gains (a reset, or gains resumed from a store), clamped into the gain box.

        :param gain_y: k_y
        :param gain_r: k_r
        """
        self._set_theta((gain_y, gain_r))

    def _set_theta(self, theta: Sequence[float]) -> None:
        """Set the gains, each clamped into its interval of the gain box."""
        low, high = self._law.low, self._law.high
        for i, gain in enumerate(theta):
            self._state[i] = min(max(gain, low[i]), high[i])

    def hold(self, u: float) -> None:
        """
        Record a control published without the law (safe control while waiting or stale).

        :param u: the control published
        """
        self._state[LAST_CONTROL] = u

    def update(self, y: float, r: float, y_m: float, dt: float,
               adapt: bool = True) -> tuple[float, float, int, int]:
        """
        Run one tick with fresh inputs.

        :param y: the measured plant output
        :param r: the reference command
        :param y_m: the reference-model output
        :param dt: the integration step, seconds
        :param adapt: False to keep the gains at this tick (the configuration's ``adapt``
            false keeps them at every tick)
        :return: ``(u, e, saturation, adaptation)``, see :func:`controller_update`
        """
        # Absurd inputs overflow to inf or NaN, which the update discards and the node
        # reports; NumPy's warnings about it would only repeat that on stderr.
        with np.errstate(over='ignore', invalid='ignore'):
            u, e, saturation, adaptation, self.excitation = controller_update(
                self._law, self._limits, self._excitation, self._state, self._ring,
                self._window, y, r, y_m, dt, adapt and self._law.adapt)
        return u, e, saturation, adaptation

    # -- the law interface (core/law_interface.py) -------------------------------------------

    def tick(self, y: float, r: float, y_m: float, dt: float, fresh: bool,
             new_sample: bool) -> LawTick:
        """
        Run one tick with the inputs ready: :meth:`update`, adapting on a fresh sample only.

        :param y: the measured plant output
        :param r: the reference command
        :param y_m: the reference-model output
        :param dt: the integration step, seconds
        :param fresh: whether the plant sample is a new one (a held one never adapts)
        :param new_sample: unused (the lesson's law runs at every tick)
        :return: the control, how it was limited, the adaptation, NaN (no prediction error)
        """
        u, _, saturation, adaptation = self.update(y, r, y_m, dt, fresh)
        return LawTick(u, saturation, adaptation, math.nan)

    def estimate_values(self) -> list[float]:
        """Return nothing: the lesson's law publishes no estimate."""
        return []

    def watched(self) -> list[tuple[str, float]]:
        """Return the gains, by name, for the divergence watch."""
        gain_y, gain_r = self.gains
        return [('k_y', gain_y), ('k_r', gain_r)]

    def frozen_at(self) -> str:
        """Say what adaptation is frozen at: the gains."""
        gain_y, gain_r = self.gains
        return f'k_y = {gain_y:g}, k_r = {gain_r:g}'

    def key_values(self) -> list[tuple[str, str]]:
        """Return the gains as ``/diagnostics`` key-values."""
        gain_y, gain_r = self.gains
        return [('gain_y', f'{gain_y:.6g}'), ('gain_r', f'{gain_r:.6g}')]

    def health(self, active: bool, running: bool, error: float,
               period: float) -> list[HealthCheck]:
        """
        Check e-modification's Euler step (while active) and the excitation (while running).

        :param active: whether the node is active
        :param running: whether it is active with its inputs, adapting or frozen
        :param error: the last tracking error
        :param period: the nominal sample period, seconds
        :return: the WARNs ``leakage`` (it explains a divergence too) and ``excitation``
        """
        checks = []
        leakage = unstable_leakage(self._config.law, error, period) if active else None
        if leakage is not None:
            checks.append(HealthCheck('leakage', WARN, leakage, True))
        threshold = self._config.excitation.excitation_threshold
        if running and self.excitation < threshold:
            checks.append(HealthCheck(
                'excitation', WARN, f'low excitation {self.excitation:.3g} < '
                f'excitation_threshold {threshold:g}: the gains need not converge to the '
                'ideal ones'))
        return checks

    def store_settings(self, key: str) -> GainSettings:
        """
        Return the settings the gains belong to.

        :param key: the user's ``gain_store_key``
        :return: the settings
        """
        law = self._config.law
        return GainSettings(law.sign_b, law.gamma_y, law.gamma_r, key)

    def learned(self) -> tuple[float, float]:
        """Return what the gain store saves: the gains."""
        return self.gains

    def resume(self, values: Sequence[float]) -> str:
        """
        Resume stored gains (clamped into the gain box).

        :param values: ``(k_y, k_r)``
        :return: what was resumed, for the log
        """
        self.set_gains(*values)
        return f'k_y = {values[0]:.9g}, k_r = {values[1]:.9g}'


def unstable_leakage(law: AdaptiveLawConfig, error: float, period: float) -> Optional[str]:
    """
    Say why e-modification's Euler step is unstable at the error ``error``; None if it is not.

    :param law: the adaptive law's configuration
    :param error: the tracking error
    :param period: the nominal sample period, seconds
    :return: the WARN's message, or None
    """
    if law.leakage != 'e_modification' or not math.isfinite(error):
        return None
    step = law.leakage_gain * max(abs(error) - law.dead_zone, 0.0) * period
    if step <= EULER_LEAKAGE_LIMIT:
        return None
    return (f'e_modification unstable at |e| = {abs(error):.3g}: leakage_gain*|e|/rate_hz = '
            f'{step:.3g} > {EULER_LEAKAGE_LIMIT:g}, each tick multiplies the gains by '
            f'{1.0 - step:.3g} (explicit Euler); lower leakage_gain or raise rate_hz')
