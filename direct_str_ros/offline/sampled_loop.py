"""
The node suite's sampled-data loop, run offline with the core's equations (no ROS).

It reproduces, tick for tick and bit for bit, what the four nodes compute in a lockstep run:
at tick ``k`` (time ``k * period``) every node uses the samples its inputs published at tick
``k - 1``, and at tick 1, before anything was published, the plant holds ``u = 0``, the
reference model holds ``r = 0`` and the controller publishes ``safe_control`` without adapting.

:func:`run_ticks` is the one tick loop: a plain function over arrays and a few named tuples
(each part of a run: :class:`TickSettings`, :class:`PlantRun`, :class:`ModelRun`,
:class:`MracRun`, :class:`StrRun`) that calls the core's plain functions, the same ones the
nodes call. :func:`simulate` builds them and runs it in pure Python;
:mod:`~direct_str_ros.offline.compiled_loop` compiles the very same function with numba for
long or many runs. It is the reference the node suite is tested against, and the
fast way to run a scenario without ROS.
"""

from collections import OrderedDict
from dataclasses import dataclass, fields, replace
import math
from typing import Any, Callable, Mapping, NamedTuple, Optional, Sequence

from direct_str_ros.core.adaptive_law import (
    AdaptiveLawConfig, clamp_integration_step, LawSettings, require_stable_leakage)
from direct_str_ros.core.control_law import ControlLawConfig, MRAC
from direct_str_ros.core.control_limits import ControlLimits, ControlLimitsConfig
from direct_str_ros.core.controller import (
    controller_update, ControllerConfig, ExcitationConfig, ExcitationSettings, LAST_CONTROL,
    require_window_ticks)
from direct_str_ros.core.direct_str import DirectStrConfig, str_state, StrSettings, StrState
from direct_str_ros.core.exact_steps import empty_table
from direct_str_ros.core.measurement_channel import channel_step
from direct_str_ros.core.plant import (
    dropout_draw, initial_state, measure, measurement_noise, plant_memo, plant_schedule,
    plant_step, plant_steps, PlantConfig, require_finite_step)
from direct_str_ros.core.reference_model import (
    discrete_coefficients, initial_state as model_initial_state, model_step, model_steps,
    ReferenceModelConfig)
from direct_str_ros.core.reference_signal import reference_value, ReferenceSignalConfig
from direct_str_ros.core.sample_period import period_ns, seconds, tick_count
from direct_str_ros.core.self_tuning_controller import str_last, str_lost, str_tick
import numpy as np

#: The columns every run has, first in the results CSV.
BASE_COLUMNS = ('time', 'reference', 'plant_output', 'model_output', 'tracking_error',
                'control')
#: The columns of a run of the lesson's law, in the order of the results CSV (a self-tuner's
#: run has its parameters instead of the two gains: :func:`scenario_columns`).
COLUMNS = BASE_COLUMNS + ('gain_y', 'gain_r')


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run: the four nodes' configurations and the timing."""

    plant: PlantConfig = PlantConfig()
    reference: ReferenceSignalConfig = ReferenceSignalConfig()
    model: ReferenceModelConfig = ReferenceModelConfig()
    control_law: ControlLawConfig = ControlLawConfig()
    tuner: DirectStrConfig = DirectStrConfig()
    law: AdaptiveLawConfig = AdaptiveLawConfig()
    safe_control: float = 0.0
    rate_hz: float = 500.0
    duration: float = 40.0
    limits: ControlLimitsConfig = ControlLimitsConfig()
    excitation: ExcitationConfig = ExcitationConfig()


#: Which part of a :class:`Scenario` each node's parameters configure (the configurations'
#: field names are the parameter names), besides the controller's ``safe_control``.
NODE_CONFIGS = {
    'reference_generator': {'reference': ReferenceSignalConfig},
    'reference_model': {'model': ReferenceModelConfig},
    'plant': {'plant': PlantConfig},
    'controller': {'law': AdaptiveLawConfig, 'limits': ControlLimitsConfig,
                   'excitation': ExcitationConfig, 'control_law': ControlLawConfig,
                   'tuner': DirectStrConfig},
}


def offline_parameters(node: str) -> dict[str, Any]:
    """
    Return the parameters of a node that the offline loop uses, with their defaults.

    :param node: one of :data:`NODE_CONFIGS`
    :return: parameter name -> default value
    """
    names = {field.name: field.default for config in NODE_CONFIGS[node].values()
             for field in fields(config)}
    if node == 'controller':
        names['safe_control'] = Scenario.safe_control
    return names


#: each configuration's field names, and each node's offline parameters (read once)
_FIELD_NAMES: dict[type, frozenset] = {}
_KNOWN: dict[str, frozenset] = {}


def _frozen(value: Any) -> Any:
    """
    Return a key for ``value`` in :func:`_built`: lists as tuples, each value with its type.

    The type is part of the key because ``1 == 1.0 == True`` (with the same hash), while a
    configuration may take one and refuse another.
    """
    if isinstance(value, (list, tuple)):
        return type(value), tuple(_frozen(item) for item in value)
    return type(value), value


def _built(config: type, values: Mapping[str, Any], built: Optional[dict]) -> Any:
    """Return ``config(**values)``, made once for the same values when ``built`` is given."""
    if built is None:
        return config(**values)
    key = (config, tuple((name, _frozen(value)) for name, value in sorted(values.items())))
    try:
        hash(key)
    except TypeError:  # a value that cannot be a key (none that the parameters take)
        return config(**values)
    if key not in built:
        built[key] = config(**values)
    return built[key]


def scenario_from_parameters(table: Mapping[str, Mapping[str, Any]], duration: float,
                             rate_hz: float, built: Optional[dict] = None
                             ) -> tuple[Scenario, dict[str, list[str]]]:
    """
    Return the scenario the nodes would run with these parameters, and what it leaves out.

    :param table: parameter values by node name (any subset; the rest keep their defaults)
    :param duration: the run's length, seconds
    :param rate_hz: the sample rate of every node
    :param built: configurations made by earlier calls, by their values (a sweep passes one
        dict to all its runs, so that a part no axis changes is made and checked once; the
        configurations are frozen, so runs can share them); None: every part made anew
    :return: ``(scenario, unused)``: ``unused`` names, by node, the parameters that only the
        nodes have (``rate_hz`` aside: timing, diagnostics, QoS, stores)
    :raises ParameterError: naming the first value that breaks a rule
    :raises KeyError: for a node that is not one of :data:`NODE_CONFIGS`
    """
    parts: dict[str, Any] = {}
    unused: dict[str, list[str]] = {}
    for node, values in table.items():
        configs = NODE_CONFIGS[node]
        for part, config in configs.items():
            if part == 'tuner' and values.get('law', ControlLawConfig.law) != 'direct_str':
                continue  # the self-tuner's parameters mean nothing to the lesson's law
            names = _FIELD_NAMES.get(config) or \
                _FIELD_NAMES.setdefault(config, frozenset(f.name for f in fields(config)))
            parts[part] = _built(config, {name: value for name, value in values.items()
                                          if name in names}, built)
        known = _KNOWN.get(node) or _KNOWN.setdefault(node, frozenset(offline_parameters(node)))
        if node == 'controller' and 'safe_control' in values:
            parts['safe_control'] = values['safe_control']
        extra = sorted(set(values) - known - {'rate_hz'})
        if extra:
            unused[node] = extra
    scenario = replace(Scenario(), duration=duration, rate_hz=rate_hz, **parts)
    # the controller's rules across its parts (safe_control finite, within the limits)
    ControllerConfig(scenario.law, scenario.limits, scenario.excitation, scenario.safe_control)
    require_stable_leakage(scenario.law, rate_hz)  # the node's rules, for sweep's runs too
    require_window_ticks(scenario.excitation, rate_hz)
    # (a plant above first order takes matrix exponentials: checked once per plant and rate)
    checked = ('finite step', id(scenario.plant), rate_hz)
    if built is None or built.get(checked) is not scenario.plant:
        require_finite_step(scenario.plant, rate_hz)
        if built is not None:
            built[checked] = scenario.plant  # (kept: its id is not reused meanwhile)
    return scenario, unused


class TickSettings(NamedTuple):
    """The run's timing, command and law: what every node's tick shares."""

    #: the sample period, nanoseconds
    step_ns: int
    #: the leading arguments of ``reference_value`` (waveform and shape)
    reference: tuple[int, float, float, float, float]
    #: :data:`~direct_str_ros.core.control_law.MRAC` or ``DIRECT_STR``
    law: int
    #: 1 if the controller's tick ``k`` uses the samples of tick ``k`` (``trigger: input``),
    #: 0 if those of tick ``k - 1``
    same_tick: int
    #: 1 if ``out``'s time, reference and model-output columns already hold the run's
    #: commands (another run of the same command, model and ticks computed them: they do not
    #: depend on the plant or the controller), 0 if the loop computes them first
    commands_given: int


class PlantRun(NamedTuple):
    """The plant's part of a run: schedule, state, disturbances, channel and step tables."""

    #: the schedule's interval start times
    times: Sequence[float]
    #: the first-order plant's coefficient of each interval (zeros above)
    a: Sequence[float]
    #: the first-order plant's input gain of each interval (zeros above)
    b: Sequence[float]
    #: the state ``[x_1 .. x_n, p, v]`` at t = 0 (``y = x_1``; updated in place)
    state: np.ndarray
    #: the actuator's natural frequency and damping ratio
    natural_frequency: float
    damping: float
    input_disturbance: float
    #: the output disturbance's amplitude and frequency
    disturbance: float
    disturbance_frequency: float
    #: the measurement noise of each tick, scaled (zeros for none)
    noise: np.ndarray
    #: 1.0 for each tick whose measurement the channel loses, else 0.0
    dropped: np.ndarray
    #: the channel's history, ``measurement_delay + 1`` slots (updated in place; see
    #: :func:`~direct_str_ros.core.measurement_channel.channel_step`)
    delayed: np.ndarray
    #: the first-order plant's memo of its exact steps (``plant_memo``; the compiled loop's
    #: keeps the scalar steps too)
    memo: np.ndarray
    #: the exact steps of a plant above first order, every step of the run in it
    #: (``ExactSteps.prefill``); an empty table for a first-order plant
    steps: np.ndarray


class ModelRun(NamedTuple):
    """The reference model's part of a run."""

    #: a first-order model's ``a_m`` and ``b_m`` (unused otherwise)
    a: float
    b: float
    #: the state at t = 0, ``y_m = x_1`` (updated in place)
    state: np.ndarray
    #: the exact steps of a model above first order (its step of one period in it); an
    #: empty table for a first-order model
    steps: np.ndarray
    #: the discrete model's coefficients (``discrete_coefficients``), empty for a
    #: continuous model
    discrete: np.ndarray


class MracRun(NamedTuple):
    """The lesson's law's part of a run (unused with the self-tuner)."""

    #: the adaptation settings
    settings: LawSettings
    limits: ControlLimits
    excitation: ExcitationSettings
    #: ``[k_y, k_r, control]`` at t = 0 (the control is ``safe_control``, published at
    #: tick 1 before any input arrived); updated in place
    state: np.ndarray
    #: the excitation window's ring buffer and running state
    ring: np.ndarray
    window: np.ndarray


class StrRun(NamedTuple):
    """The self-tuner's part of a run (unused with the lesson's law)."""

    settings: StrSettings
    limits: ControlLimits
    #: its state (updated in place)
    state: StrState
    #: its last control (``safe_control`` at t = 0), re-fill and whether it stepped
    #: (``str_last``; updated in place)
    last: np.ndarray
    #: False: the estimate stays as it started (the controller's ``adapt``)
    adapt: bool


def run_ticks(out: np.ndarray, tick: TickSettings, plant: PlantRun, model: ModelRun,
              mrac: MracRun, tuner: StrRun) -> None:
    """
    Run ``out.shape[0]`` ticks of the four nodes' loop; row ``k - 1`` gets tick ``k``.

    Each row holds the run's columns (:func:`scenario_columns`): what the nodes published at
    tick ``k``. A plain function (numba compiles it unchanged): the arguments are arrays and
    named tuples of numbers, tuples and arrays, which :func:`simulate` builds. The command
    and the model's output depend on nothing downstream: a first pass computes them into
    ``out`` (or another run of a sweep did: ``tick.commands_given``), then the loop runs the
    plant and the controller on them.

    :param out: the ``(ticks, columns)`` array to fill
    :param tick: timing, command and law
    :param plant: the plant's schedule, state, disturbances, channel and step tables
    :param model: the reference model's coefficients, state and step tables
    :param mrac: the lesson's law's settings, limits, state and excitation buffers
    :param tuner: the self-tuner's settings, limits, state, last control and ``adapt``
    """
    step_ns = tick.step_ns
    waveform, offset, amplitude, frequency, step_time = tick.reference
    period = seconds(step_ns)
    model_state, plant_state, delayed = model.state, plant.state, plant.delayed
    law, state, tuner_state, tuner_last = mrac.settings, mrac.state, tuner.state, tuner.last
    y_m, u = model_state[0], 0.0
    r_prev = m_prev = 0.0
    delay = delayed.shape[0] - 1
    plant_initial = plant_state[0]
    y_good = math.nan  # the last good measurement the controller holds
    law_index, same_tick = tick.law, tick.same_tick != 0
    previous_good = False  # whether the plant's sample of the previous tick was good
    estimates = tuner_state.theta.shape[0]
    # (the fields read every tick, as locals: the pure-Python loop reads them fastest so)
    model_a, model_b, model_steps, model_discrete = model.a, model.b, model.steps, model.discrete
    memo, steps, times, plant_a, plant_b = plant.memo, plant.steps, plant.times, plant.a, plant.b
    frequency_n, damping, input_disturbance = (
        plant.natural_frequency, plant.damping, plant.input_disturbance)
    disturbance, disturbance_frequency = plant.disturbance, plant.disturbance_frequency
    noise, dropped = plant.noise, plant.dropped
    limits, excitation, ring, window = mrac.limits, mrac.excitation, mrac.ring, mrac.window
    str_settings, str_limits, adapt = tuner.settings, tuner.limits, law.adapt
    if tick.commands_given == 0:
        # The command and the model's output first: they depend on nothing downstream.
        for k in range(1, out.shape[0] + 1):
            now = seconds(k * step_ns)
            r = reference_value(waveform, offset, amplitude, frequency, step_time, now)
            # The model holds r = 0 until the first command arrives (r_prev 0.0 at tick 1).
            y_m = model_step(model_a, model_b, model_steps, model_discrete, model_state,
                             r_prev, period)
            row = out[k - 1]
            row[0], row[1], row[3] = now, r, y_m
            r_prev = r
        r_prev = 0.0
    for k in range(1, out.shape[0] + 1):
        row = out[k - 1]
        now, previous, r, y_m = row[0], seconds((k - 1) * step_ns), row[1], row[3]
        plant_state[0] = plant_step(memo, steps, times, plant_a, plant_b, frequency_n, damping,
                                    input_disturbance, plant_state, u, previous, now)
        y = measure(plant_state[0], disturbance, disturbance_frequency, noise[k - 1], now)
        y = channel_step(delayed, k, y, delay, plant_initial, dropped[k - 1] > 0.0)
        if same_tick and not math.isnan(y):
            y_good = y  # the controller acts on this tick's samples
        r_in, m_in = (r, y_m) if same_tick else (r_prev, m_prev)
        if (k == 1 and not same_tick) or math.isnan(y_good):
            # safe_control: no good measurement yet
            u = state[LAST_CONTROL] if law_index == MRAC else tuner_last[0]
        elif law_index == MRAC:
            u, _, _, _, _ = controller_update(
                law, limits, excitation, state, ring, window, y_good, r_in, m_in,
                clamp_integration_step(period, period), adapt)
        elif (not math.isnan(y)) if same_tick else previous_good:
            u = str_tick(str_settings, str_limits, tuner_state, tuner_last, y_good, r_in,
                         period, tuner.adapt).control
        else:  # the sample was lost: the law on the last good one, no estimation a while
            u = str_lost(str_settings, str_limits, tuner_state, tuner_last, r_in, period).control
        row[2], row[4], row[5] = y, y - y_m, u
        if law_index == MRAC:
            row[6], row[7] = state[0], state[1]
        else:
            for i in range(estimates):
                row[6 + i] = tuner_state.theta[i]
            row[6 + estimates] = str_settings.t0
        r_prev, m_prev = r, y_m
        previous_good = not math.isnan(y)
        if not same_tick and previous_good:
            y_good = y


#: ``loop(out, tick, plant, model, mrac, tuner)``: :func:`run_ticks` or a compiled copy of it.
TickLoop = Callable[..., None]

#: The columns of a run that depend on the command, the model and the ticks alone: time,
#: reference, model_output (:data:`BASE_COLUMNS`).
COMMAND_COLUMNS = (0, 1, 3)


class CommandCache:
    """
    The command columns of the last runs, for runs of the same command, model and ticks.

    A sweep over the plant or the controller runs the same command and reference model
    every time: the loop computes them once (:data:`COMMAND_COLUMNS`, the same bits as
    computed anew) and later runs copy them. Keyed by the ``repr`` of the reference and
    model configurations, the period and the tick count (their fields are numbers, strings
    and tuples of floats, whatever they were given as: ``repr`` tells ``1`` from ``1.0`` and
    ``0.0`` from ``-0.0``, and gives every float exactly).

    :param size: how many distinct commands it keeps (the least recently used go first)
    """

    def __init__(self, size: int = 8) -> None:
        self._size = size
        self._columns: OrderedDict[str, np.ndarray] = OrderedDict()

    @staticmethod
    def key(scenario: Scenario, step_ns: int, ticks: int) -> str:
        """
        Return the key of a run's commands.

        :param scenario: the run
        :param step_ns: its period, nanoseconds
        :param ticks: its tick count
        :return: the key
        """
        return repr((scenario.reference, scenario.model, step_ns, ticks))

    def get(self, key: str) -> Optional[np.ndarray]:
        """
        Return the command columns stored under ``key``, or None.

        :param key: from :meth:`key`
        :return: a ``(3, ticks)`` array, not to be written to
        """
        columns = self._columns.get(key)
        if columns is not None:
            self._columns.move_to_end(key)
        return columns

    def put(self, key: str, columns: np.ndarray) -> None:
        """
        Store a run's command columns.

        :param key: from :meth:`key`
        :param columns: ``(3, ticks)``, a copy the cache owns
        """
        self._columns[key] = columns
        self._columns.move_to_end(key)
        while len(self._columns) > self._size:
            self._columns.popitem(last=False)


def simulate(scenario: Scenario, loop: TickLoop = run_ticks,
             commands: Optional[CommandCache] = None) -> dict[str, np.ndarray]:
    """
    Run the sampled-data loop of the node suite offline.

    Row ``k - 1`` holds what was published at tick ``k``; ``tracking_error`` is
    ``plant_output - model_output`` of the same row (the controller publishes that error one
    tick later, when it receives those samples).

    :param scenario: the configurations and timing
    :param loop: the tick loop to run (the compiled loop passes its compiled copy)
    :param commands: where runs of a sweep share their command columns (None: computed)
    :return: one array per column of the run (:func:`scenario_columns`)
    """
    step_ns = period_ns(scenario.rate_hz)
    columns = scenario_columns(scenario)
    out = np.empty((tick_count(scenario.duration, scenario.rate_hz), len(columns)), order='F')
    plant, model, law = scenario.plant, scenario.model, scenario.law
    times, a, b = plant_schedule(plant)
    if loop is not run_ticks:  # compiled: numba takes arrays, not tuples of any length
        times, a, b = (np.array(values, dtype=float) for values in (times, a, b))
    scenario.limits.bounds(scenario.safe_control)
    limits = scenario.limits.limits()
    # (the offline loop reports no excitation: the window is kept only for a freeze)
    ring, window = scenario.excitation.buffers(seconds(step_ns), monitor=False)
    ticks = out.shape[0]
    noise = np.zeros(ticks)
    if plant.output_noise_stddev > 0.0:
        noise[:] = [plant.output_noise_stddev * measurement_noise(plant.noise_seed, k)
                    for k in range(1, ticks + 1)]
    dropped = np.zeros(ticks)
    if plant.measurement_dropout > 0.0:
        dropped[:] = [dropout_draw(plant.noise_seed, k) < plant.measurement_dropout
                      for k in range(1, ticks + 1)]
    exact = plant_steps(plant)
    steps = empty_table() if exact is None else \
        exact.prefill(plant.schedule_times, step_ns, ticks)
    model_a, model_b = model.first_order() if model.order == 1 and not model.discrete \
        else (0.0, 0.0)
    model_exact = model_steps(model)
    model_table = empty_table()
    if model_exact is not None:
        model_exact.add(0, seconds(step_ns))
        model_table = model_exact.table
    key = cached = None
    if commands is not None:
        key = commands.key(scenario, step_ns, ticks)
        cached = commands.get(key)
        if cached is not None:
            for row, column in enumerate(COMMAND_COLUMNS):
                out[:, column] = cached[row]
    tick = TickSettings(step_ns, scenario.reference.arguments(), scenario.control_law.index,
                        int(scenario.control_law.same_tick), int(cached is not None))
    plant_run = PlantRun(
        times, a, b, initial_state(plant), plant.actuator_natural_frequency,
        plant.actuator_damping_ratio, plant.input_disturbance,
        plant.output_disturbance_amplitude, plant.output_disturbance_frequency, noise, dropped,
        np.zeros(plant.measurement_delay + 1), plant_memo(scalar_steps=loop is not run_ticks),
        steps)
    model_run = ModelRun(model_a, model_b, model_initial_state(model), model_table,
                         discrete_coefficients(model))
    mrac = MracRun(law.settings(), limits, scenario.excitation.settings(monitor=False),
                   np.append(law.initial_theta(), float(scenario.safe_control)), ring, window)
    tuner = StrRun(scenario.tuner.settings(), limits, str_state(scenario.tuner),
                   str_last(scenario.safe_control), mrac.settings.adapt)
    # A diverging run overflows to inf and NaN, which its columns show; NumPy's warnings
    # about every such operation would only repeat it.
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
        loop(out, tick, plant_run, model_run, mrac, tuner)
    if commands is not None and cached is None:
        commands.put(key, np.array([out[:, column] for column in COMMAND_COLUMNS]))
    return {name: out[:, index] for index, name in enumerate(columns)}


def scenario_columns(scenario: Scenario) -> tuple[str, ...]:
    """
    Return the columns of a run: the common ones, then the law's parameters.

    :param scenario: the run
    :return: :data:`COLUMNS` for the lesson's law; for the self-tuner its estimate
        ``r0, ..., s0, ...`` and ``t0`` instead of the two gains
    """
    if scenario.control_law.index == MRAC:
        return COLUMNS
    return BASE_COLUMNS + scenario.tuner.parameter_names + ('t0',)
