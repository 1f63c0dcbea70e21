"""
The offline tick loop of :mod:`~direct_str_ros.offline.sampled_loop`, compiled with numba.

For long or many offline runs (parameter sweeps, Monte-Carlo studies). Nothing is written
twice: numba compiles :func:`~direct_str_ros.offline.sampled_loop.run_ticks` and the core's
plain functions it calls, as they are, so the compiled loop computes bit for bit what the
pure-Python loop and the nodes compute (tested). numba is optional
(``pip install direct_str_ros[fast]``); :func:`available` tells, and nothing else in the
package needs it.

Atomic reference counts, which numba takes on every array passed to a function that is
not inlined, cost a large share of the loop's time (docs/performance.md has the figures).
So the core functions that take arrays are inlined into the loop (``inline='always'``), and
the loop runs on views of its arrays without numba's reference counts (:func:`_view`; the
caller keeps the arrays alive for the call). The compiled code is cached on disk under a
key made of the source of every function it contains, so a change in any of them compiles
anew and nothing stale is ever loaded.
"""

import hashlib
import inspect
import os
from pathlib import Path
from typing import Optional

from direct_str_ros.core import adaptive_law, control_limits, controller, direct_str
from direct_str_ros.core import discretization, self_tuning_controller
from direct_str_ros.core import exact_steps, excitation, measurement_channel, plant
from direct_str_ros.core import reference_model
from direct_str_ros.core import reference_signal, sample_period
from direct_str_ros.core import step_memo
from direct_str_ros.offline.sampled_loop import run_ticks, Scenario, simulate, TickLoop
import numpy as np

try:
    import numba
    from numba.core import cgutils, types
    from numba.extending import intrinsic, overload, register_jitable
except ImportError:  # pragma: no cover - depends on the installation
    numba = None

#: The core's plain functions the tick loop calls that take arrays: inlined into the loop.
_INLINED = (
    plant.plant_step, plant.advance_output, exact_steps.advance_state, exact_steps.step_state,
    reference_model.model_step, reference_model.discrete_model_step,
    measurement_channel.channel_step,
    self_tuning_controller.str_update, direct_str.str_step,
    direct_str.str_applied, direct_str.rls_update, direct_str.rst_control,
    direct_str.regressor, direct_str._shift_in, direct_str._filtered,
    self_tuning_controller._all_finite,
    controller.controller_update, controller.controller_tick,
    excitation.excitation_update, excitation.window_excitation, adaptive_law.integrate_gains,
    adaptive_law.gain_rate, adaptive_law.control, control_limits.limit_control,
)
#: The other core functions it calls, directly or indirectly: compiled as functions.
_CALLED = (
    sample_period.seconds, step_memo.step_memo, step_memo.memo_row, step_memo.memo_keep,
    discretization.zoh_coefficients, discretization.zoh_step, plant.plant_memo,
    exact_steps.schedule_index, exact_steps.find_step, exact_steps.segment_end,
    plant.actuator_exponential, plant.zoh_matrices, plant.apply_zoh,
    plant.advance_with_actuator, plant.measure, reference_signal.reference_value,
    adaptive_law.dead_zone_error, adaptive_law._squares, adaptive_law._error_terms,
    adaptive_law._component_rate, adaptive_law._constrained_rate, adaptive_law._euler_gain,
    adaptive_law.clamp_integration_step, excitation.smallest_eigenvalue,
    excitation.product_count,
)
_compiled: Optional[TickLoop] = None
# the compiled parts of _views_of, set by compiled_tick_loop
_loop: Optional[TickLoop] = None
_view = None

if numba is not None:
    @intrinsic
    def _address_as_pointer(typing_context, address):
        """Return the integer ``address`` as a pointer (numba intrinsic)."""
        def generate(context, builder, signature, arguments):
            return builder.inttoptr(arguments[0], cgutils.voidptr_t)
        return types.voidptr(address), generate


def _uncounted_view(array: np.ndarray) -> np.ndarray:
    """Return a float64 view of ``array``'s memory that numba keeps no reference count of."""
    return numba.carray(_address_as_pointer(array.ctypes.data), array.shape, np.float64)


def available() -> bool:
    """
    Tell whether numba is installed, so that :func:`simulate_compiled` can run.

    :return: True if it is
    """
    return numba is not None


def source_key() -> str:
    """
    Return a digest of the source of every function the compiled loop is made of.

    :return: 16 hex digits; they change whenever any of those functions changes
    """
    digest = hashlib.sha256(numba.__version__.encode() if numba else b'')
    for function in (run_ticks, _views_of, _uncounted_view, *_INLINED, *_CALLED):
        digest.update(inspect.getsource(function).encode())
    return digest.hexdigest()[:16]


def cache_directory() -> Path:
    """
    Return where the compiled loop is cached: one directory per :func:`source_key`.

    ``DIRECT_STR_ROS_CACHE`` overrides the base directory (default: ``$XDG_CACHE_HOME`` or
    ``~/.cache``, then ``direct_str_ros/compiled_loop``).

    :return: the directory (not created here)
    """
    base = os.environ.get('DIRECT_STR_ROS_CACHE') or os.path.join(
        os.environ.get('XDG_CACHE_HOME') or os.path.expanduser('~/.cache'),
        'direct_str_ros', 'compiled_loop')
    return Path(base) / source_key()


def _inline(function) -> None:
    """Have numba inline ``function`` wherever compiled code calls it."""
    def typing(*args):
        return function
    typing.__signature__ = inspect.signature(function)
    overload(function, inline='always')(typing)


def _views_of(out, step_ns, reference, plant_times, plant_a, plant_b, plant_state,
              plant_extra, noise, delayed, dropped, model_a, model_b, model_state, model_steps,
              model_discrete, law, limits, excitation, state, ring, window, memo, steps, choice,
              tuner, tuner_state, tuner_last):
    """Call the compiled ``run_ticks`` on views of its arrays without reference counts."""
    _loop(_view(out), step_ns, reference, _view(plant_times), _view(plant_a), _view(plant_b),
          _view(plant_state), plant_extra, _view(noise), _view(delayed), _view(dropped),
          model_a, model_b, _view(model_state), _view(model_steps), _view(model_discrete),
          law, limits, excitation,
          _view(state), _view(ring),
          _view(window), _view(memo), _view(steps), choice, tuner, tuner_state,
          _view(tuner_last))


def compiled_tick_loop() -> TickLoop:
    """
    Return ``run_ticks`` compiled with numba (compiled or loaded at the first call).

    The core's functions stay ordinary Python functions; numba is only told to compile (or
    inline) them where the compiled loop calls them.

    :return: the compiled loop, with the signature of ``run_ticks``
    :raises ImportError: if numba is not installed
    """
    global _compiled, _loop, _view
    if not available():
        raise ImportError('the compiled loop needs numba: pip install direct_str_ros[fast]')
    if _compiled is None:
        for function in _INLINED:
            _inline(function)
        for function in _CALLED:
            register_jitable(function)
        # read when caching is enabled, i.e. by the decorations below
        numba.config.CACHE_DIR = str(cache_directory())
        _view = numba.njit(cache=True)(_uncounted_view)
        _loop = numba.njit(cache=True)(run_ticks)
        _compiled = numba.njit(cache=True)(_views_of)
    return _compiled


def simulate_compiled(scenario: Scenario) -> dict[str, np.ndarray]:
    """
    Run the scenario's sampled loop with the compiled tick loop.

    :param scenario: the configurations and timing
    :return: one array per name in :data:`~direct_str_ros.offline.sampled_loop.COLUMNS`
    :raises ImportError: if numba is not installed
    """
    return simulate(scenario, compiled_tick_loop())
