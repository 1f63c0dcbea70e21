"""
The offline tick loop of :mod:`~direct_str_ros.offline.sampled_loop`, compiled with numba.

For long or many offline runs (parameter sweeps, Monte-Carlo studies). Nothing is written
twice: numba compiles :func:`~direct_str_ros.offline.sampled_loop.run_ticks` and the core's
plain functions it calls, as they are, so the compiled loop computes bit for bit what the
pure-Python loop and the nodes compute (tested). numba is optional
(``pip install direct_str_ros[fast]``); :func:`available` tells, and nothing else in the
package needs it.
"""

from typing import Optional

from direct_str_ros.core import adaptive_law, control_limits, controller, discretization
from direct_str_ros.core import excitation, plant, reference_signal, sample_period
from direct_str_ros.offline.sampled_loop import run_ticks, Scenario, simulate, TickLoop
import numpy as np

try:
    import numba
    from numba.extending import register_jitable
except ImportError:  # pragma: no cover - depends on the installation
    numba = None

#: The core's plain functions the tick loop calls, directly or indirectly.
_KERNEL_FUNCTIONS = (
    sample_period.seconds, discretization.zoh_coefficients, discretization.zoh_step,
    plant.schedule_index, plant.advance_output, plant.zoh_matrices, plant._matmul4,
    plant.apply_zoh,
    plant.advance_with_actuator, plant.plant_step, plant.measure,
    reference_signal.reference_value,
    adaptive_law.control, adaptive_law.dead_zone_error, adaptive_law.gain_rate,
    adaptive_law._constrained_rate, adaptive_law.integrate_gains,
    adaptive_law.clamp_integration_step, control_limits.limit_control,
    excitation.smallest_eigenvalue, excitation.excitation_update, controller.controller_update,
)
_compiled: Optional[TickLoop] = None


def available() -> bool:
    """
    Tell whether numba is installed, so that :func:`simulate_compiled` can run.

    :return: True if it is
    """
    return numba is not None


def compiled_tick_loop() -> TickLoop:
    """
    Return ``run_ticks`` compiled with numba (compiled at the first call, then reused).

    The core's functions stay ordinary Python functions; ``register_jitable`` only tells
    numba to compile them where the compiled loop calls them.

    :return: the compiled loop
    :raises ImportError: if numba is not installed
    """
    global _compiled
    if not available():
        raise ImportError('the compiled loop needs numba: pip install direct_str_ros[fast]')
    if _compiled is None:
        for function in _KERNEL_FUNCTIONS:
            register_jitable(function)
        # No on-disk cache: numba's cache would not notice a change in the core's functions.
        _compiled = numba.njit(run_ticks)
    return _compiled


def simulate_compiled(scenario: Scenario) -> dict[str, np.ndarray]:
    """
    Run the scenario's sampled loop with the compiled tick loop.

    :param scenario: the configurations and timing
    :return: one array per name in :data:`~direct_str_ros.offline.sampled_loop.COLUMNS`
    :raises ImportError: if numba is not installed
    """
    return simulate(scenario, compiled_tick_loop())
