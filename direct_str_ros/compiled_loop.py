"""
The offline sampled loop of :mod:`~direct_str_ros.sampled_loop`, compiled with numba.

For long or many offline runs (parameter sweeps, Monte-Carlo studies): the command, the
plant's and the model's exact discretization coefficients are computed for every tick with
NumPy, and the coupled recursion (plant output, adaptive gains, control), which cannot be
vectorized, runs in one compiled loop. It is the same arithmetic in the same order as the
pure core, and tests hold it equal to :func:`~direct_str_ros.sampled_loop.simulate` within
1e-12. It needs numba (``pip install direct_str_ros[fast]``); :func:`available` tells.
Gain-rate modifications, being Python callables, are not supported here.
"""

from bisect import bisect_right
import math
from typing import Callable

from direct_str_ros.discretization import zoh_coefficients
from direct_str_ros.reference_signal import ReferenceSignal
from direct_str_ros.sample_period import period_ns, seconds, tick_count
from direct_str_ros.sampled_loop import COLUMNS, Scenario
import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - depends on the installation
    njit = None


def available() -> bool:
    """
    Tell whether numba is installed, so that :func:`simulate_compiled` can run.

    :return: True if it is
    """
    return njit is not None


def _loop(r: np.ndarray, plant_phi: np.ndarray, plant_gamma: np.ndarray, model_phi: float,
          model_gamma: float, y0: float, m0: float, gain_y: float, gain_r: float,
          rate_y: float, rate_r: float, dt: float, safe_control: float) -> np.ndarray:
    """Run the coupled recursion; row k - 1 holds tick k (see ``sampled_loop.simulate``)."""
    ticks = r.size - 1
    out = np.empty((ticks, 6))
    y, y_m, u = y0, m0, 0.0
    r_prev = 0.0
    for k in range(1, ticks + 1):
        y_prev, m_prev = y, y_m
        y_m = model_phi * y_m + model_gamma * r_prev
        y = plant_phi[k] * y + plant_gamma[k] * u
        if k == 1:
            u = safe_control
        else:
            e = y_prev - m_prev
            u = gain_y * y_prev + gain_r * r_prev
            new_y = gain_y + (rate_y * y_prev * e) * dt
            new_r = gain_r + (rate_r * r_prev * e) * dt
            if math.isfinite(new_y) and math.isfinite(new_r):
                gain_y, gain_r = new_y, new_r
        out[k - 1, 0] = y
        out[k - 1, 1] = y_m
        out[k - 1, 2] = u
        out[k - 1, 3] = gain_y
        out[k - 1, 4] = gain_r
        r_prev = r[k]
        out[k - 1, 5] = r_prev
    return out


_compiled: Callable[..., np.ndarray] = _loop if njit is None else njit(cache=True)(_loop)


def _plant_coefficients(scenario: Scenario, times: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per tick k, ``(phi, gamma)`` with ``y_k = phi*y_(k-1) + gamma*u`` over [t_(k-1), t_k]."""
    plant = scenario.plant
    a = np.array(plant.schedule_a)
    b = np.array(plant.schedule_b)
    start, h = times[:-1], np.diff(times)
    index = np.maximum(np.searchsorted(plant.schedule_times, start, side='right') - 1, 0)
    a_k, b_k = a[index], b[index]
    phi = np.exp(a_k * h)
    with np.errstate(divide='ignore', invalid='ignore'):
        gamma = np.where(a_k == 0.0, b_k * h, b_k * np.expm1(a_k * h) / a_k)
    # A schedule change strictly inside a step: compose the exact segments, as the plant does.
    for change in plant.schedule_times[1:]:
        k = bisect_right(times, change)
        if 0 < k < times.size and times[k - 1] < change < times[k]:
            phi_k, gamma_k = 1.0, 0.0
            t, i = times[k - 1], bisect_right(plant.schedule_times, times[k - 1]) - 1
            while t < times[k]:
                end = min(times[k], plant.schedule_times[i + 1]
                          if i + 1 < len(plant.schedule_times) else math.inf)
                p, g = zoh_coefficients(plant.schedule_a[i], plant.schedule_b[i], end - t)
                phi_k, gamma_k = p * phi_k, p * gamma_k + g
                t, i = end, i + 1
            phi[k - 1], gamma[k - 1] = phi_k, gamma_k
    return np.concatenate(([1.0], phi)), np.concatenate(([0.0], gamma))


def simulate_compiled(scenario: Scenario) -> dict[str, np.ndarray]:
    """
    Run the scenario's sampled loop with the compiled kernel.

    :param scenario: the configurations and timing
    :return: one array per name in :data:`~direct_str_ros.sampled_loop.COLUMNS`
    :raises ImportError: if numba is not installed
    """
    if not available():
        raise ImportError('the compiled loop needs numba: pip install direct_str_ros[fast]')
    step_ns = period_ns(scenario.rate_hz)
    ticks = tick_count(scenario.duration, scenario.rate_hz)
    times = np.arange(ticks + 1, dtype=np.int64) * step_ns / 1e9
    h = seconds(step_ns)
    r = ReferenceSignal(scenario.reference).values(times)
    plant_phi, plant_gamma = _plant_coefficients(scenario, times)
    model_phi, model_gamma = zoh_coefficients(scenario.model.a_m, scenario.model.b_m, h)
    law = scenario.law
    out = _compiled(r, plant_phi, plant_gamma, model_phi, model_gamma,
                    scenario.plant.initial_output, scenario.model.initial_output,
                    law.initial_gain_y, law.initial_gain_r, -law.sign_b * law.gamma_y,
                    -law.sign_b * law.gamma_r, h, scenario.safe_control)
    columns = {'time': times[1:], 'reference': out[:, 5], 'plant_output': out[:, 0],
               'model_output': out[:, 1], 'tracking_error': out[:, 0] - out[:, 1],
               'control': out[:, 2], 'gain_y': out[:, 3], 'gain_r': out[:, 4]}
    return {name: columns[name] for name in COLUMNS}
