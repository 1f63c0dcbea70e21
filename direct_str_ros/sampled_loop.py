"""
The node suite's sampled-data loop, run offline with the pure core (no ROS).

It reproduces, tick for tick and bit for bit, what the four nodes compute in a lockstep run:
at tick ``k`` (time ``k * period``) every node uses the samples its inputs published at tick
``k - 1``, and at tick 1, before anything was published, the plant holds ``u = 0``, the
reference model holds ``r = 0`` and the controller publishes ``safe_control`` without adapting.
It serves as the reference the node suite is tested against, and as the fast way to run a
scenario without ROS.
"""

from dataclasses import dataclass
import math

from direct_str_ros.adaptive_law import (
    AdaptiveLawConfig, clamp_integration_step, DirectAdaptiveLaw)
from direct_str_ros.plant import FirstOrderPlant, PlantConfig
from direct_str_ros.reference_model import ReferenceModel, ReferenceModelConfig
from direct_str_ros.reference_signal import ReferenceSignal, ReferenceSignalConfig
from direct_str_ros.sample_period import period_ns, seconds, tick_count
import numpy as np

#: The columns of a run, in the order of the results CSV.
COLUMNS = ('time', 'reference', 'plant_output', 'model_output', 'tracking_error', 'control',
           'gain_y', 'gain_r')


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run: the four nodes' configurations and the timing."""

    plant: PlantConfig = PlantConfig()
    reference: ReferenceSignalConfig = ReferenceSignalConfig()
    model: ReferenceModelConfig = ReferenceModelConfig()
    law: AdaptiveLawConfig = AdaptiveLawConfig()
    safe_control: float = 0.0
    rate_hz: float = 500.0
    duration: float = 40.0


def simulate(scenario: Scenario) -> dict[str, np.ndarray]:
    """
    Run the sampled-data loop of the node suite offline.

    Row ``k - 1`` holds what was published at tick ``k``; ``tracking_error`` is
    ``plant_output - model_output`` of the same row (the controller publishes that error one
    tick later, when it receives those samples).

    :param scenario: the configurations and timing
    :return: one array per name in :data:`COLUMNS`
    """
    step_ns = period_ns(scenario.rate_hz)
    period = seconds(step_ns)
    ticks = tick_count(scenario.duration, scenario.rate_hz)
    plant = FirstOrderPlant(scenario.plant)
    model = ReferenceModel(scenario.model)
    law = DirectAdaptiveLaw(scenario.law)
    signal = ReferenceSignal(scenario.reference)
    out = np.empty((ticks, len(COLUMNS)))
    r_prev = y_prev = m_prev = None
    u_prev = 0.0
    for k in range(1, ticks + 1):
        now_ns, previous_ns = k * step_ns, (k - 1) * step_ns
        r = signal.value(seconds(now_ns))
        y_m = model.advance(0.0 if r_prev is None else r_prev, seconds(now_ns - previous_ns))
        y = plant.advance(u_prev, seconds(previous_ns), seconds(now_ns))
        if r_prev is None:
            u = scenario.safe_control
        else:
            dt = clamp_integration_step(seconds(now_ns - previous_ns), period)
            u = law.step(y_prev, r_prev, m_prev, dt).control
        gain_y, gain_r = law.gains
        out[k - 1] = (seconds(now_ns), r, y, y_m, y - y_m, u, gain_y, gain_r)
        r_prev, y_prev, m_prev, u_prev = r, y, y_m, u
    return {name: out[:, index] for index, name in enumerate(COLUMNS)}


def rms_after(time: np.ndarray, error: np.ndarray, start: float) -> float:
    """
    Return the RMS of ``error`` over the samples with ``time >= start``.

    :param time: sample times, seconds
    :param error: the tracking error at those times
    :param start: the first time included, seconds
    :return: the RMS, NaN if no sample qualifies
    """
    mask = time >= start
    if not mask.any():
        return math.nan
    return float(np.sqrt(np.mean(error[mask] ** 2)))
