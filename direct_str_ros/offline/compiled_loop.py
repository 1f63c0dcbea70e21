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
the loop runs on views of its arrays without numba's reference counts (:func:`_views_of`:
every array in its arguments, inside their named tuples too, found from their types; the
caller keeps the arrays alive for the call). The compiled code is cached on disk under a
key made of the source of every function it contains, so a change in any of them compiles
anew and nothing stale is ever loaded.
"""

import ast
import hashlib
import inspect
import os
from pathlib import Path
import textwrap
from typing import Any, Callable, Optional

from direct_str_ros.core import adaptive_law, control_limits, controller, direct_str
from direct_str_ros.core import exact_steps, excitation, measurement_channel, plant
from direct_str_ros.core import reference_model, self_tuning_controller, step_memo
from direct_str_ros.offline.sampled_loop import run_ticks, Scenario, simulate, TickLoop
import numpy as np

try:
    import numba
    from numba.core import cgutils, types
    from numba.extending import intrinsic, overload, register_jitable
except ImportError:  # pragma: no cover - depends on the installation
    numba = None

#: The package whose functions the compiled loop is made of (besides the loop itself).
CORE_PACKAGE = 'direct_str_ros.core'
#: The core's plain functions the tick loop calls that take arrays: inlined into the loop
#: (a choice made for speed; every other function it calls is found by :func:`core_calls`).
_INLINED = (
    plant.plant_step, plant.advance_output, exact_steps.advance_state, exact_steps.step_state,
    reference_model.model_step, reference_model.discrete_model_step,
    measurement_channel.channel_step, step_memo.memo_row, step_memo.memo_slot,
    step_memo.memo_keep, self_tuning_controller.str_tick, self_tuning_controller.str_lost,
    self_tuning_controller._held_tick,
    self_tuning_controller.str_refill, self_tuning_controller.str_update, direct_str.str_step,
    direct_str.str_applied, direct_str.rls_update, direct_str.rst_control,
    direct_str.regressor, direct_str._shift_in, direct_str._filtered,
    self_tuning_controller._all_finite,
    controller.controller_update, controller.controller_tick,
    excitation.excitation_update, excitation.window_excitation, adaptive_law.integrate_gains,
    adaptive_law.control, control_limits.limit_control,
)


def _callee(expression: ast.expr, namespace: dict[str, Any]) -> Optional[Callable]:
    """Return the core function a call's ``f`` or ``module.f`` names, None for any other."""
    if isinstance(expression, ast.Name):
        value = namespace.get(expression.id)
    elif isinstance(expression, ast.Attribute) and isinstance(expression.value, ast.Name):
        value = getattr(namespace.get(expression.value.id), expression.attr, None)
    else:
        return None
    if inspect.isfunction(value) and value.__module__.startswith(CORE_PACKAGE + '.'):
        return value
    return None


def core_calls(root: Callable) -> tuple[Callable, ...]:
    """
    Return every function of the core that ``root`` calls, directly or indirectly.

    Read from the source (each call of a name or a module's attribute that is a function of
    :data:`CORE_PACKAGE`), so the list numba is given is the call graph, not a copy of it.

    :param root: a plain Python function
    :return: the functions, sorted by module and name
    """
    found: dict[Callable, None] = {}
    pending = [root]
    while pending:
        function = pending.pop()
        tree = ast.parse(textwrap.dedent(inspect.getsource(function)))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                callee = _callee(node.func, function.__globals__)
                if callee is not None and callee not in found:
                    found[callee] = None
                    pending.append(callee)
    return tuple(sorted(found, key=lambda f: (f.__module__, f.__qualname__)))


def _compiled_functions() -> tuple[tuple[Callable, ...], tuple[Callable, ...]]:
    """Return the functions to inline and those to compile as functions; check the choice."""
    reached = core_calls(run_ticks)
    stray = [f.__qualname__ for f in _INLINED if f not in reached]
    if stray:
        raise RuntimeError(f'compiled_loop._INLINED names functions run_ticks does not call: '
                           f'{stray}')
    return _INLINED, tuple(f for f in reached if f not in _INLINED)


_compiled: Optional[TickLoop] = None
# the compiled run_ticks, which _views_of calls; set by compiled_tick_loop
_loop: Optional[TickLoop] = None


def _uncounted_value(context, builder, value_type, value):
    """
    Return ``value`` with every array in it (at any depth of tuples) left uncounted.

    An array whose meminfo is null is one numba takes and drops no reference count of (what
    ``numba.carray`` makes of a pointer); the rest of the array (data, shape, strides) is
    the same, so it is a view of the same memory. The code generation of ``_uncounted``.

    :param context: numba's target context
    :param builder: the LLVM IR builder
    :param value_type: ``value``'s numba type
    :param value: the LLVM value
    :return: the LLVM value of the same type
    """
    if isinstance(value_type, types.Array):
        array = context.make_array(value_type)(context, builder, value)
        array.meminfo = cgutils.get_null_value(array.meminfo.type)
        array.parent = cgutils.get_null_value(array.parent.type)
        return array._getvalue()
    if isinstance(value_type, types.BaseTuple):
        members = [_uncounted_value(context, builder, member,
                                    builder.extract_value(value, index))
                   for index, member in enumerate(value_type.types)]
        return context.make_tuple(builder, value_type, members)
    # anything else as it is; returned as a new reference, as every returned value is
    context.nrt.incref(builder, value_type, value)
    return value


def _uncounted_typing(typing_context, value):
    """Type ``_uncounted(value)``: the same type, views of its arrays without counts."""
    def generate(context, builder, signature, arguments):
        return _uncounted_value(context, builder, signature.args[0], arguments[0])
    return value(value), generate


#: ``_uncounted(value)`` in compiled code: ``value``, its arrays viewed without counts
_uncounted = intrinsic(_uncounted_typing) if numba is not None else None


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
    inlined, called = _compiled_functions()
    for function in (run_ticks, _views_of, _uncounted_typing, _uncounted_value, *inlined,
                     *called):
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


def _views_of(*arguments):
    """Call the compiled ``run_ticks`` on views of its arrays without reference counts."""
    _loop(*_uncounted(arguments))


def compiled_tick_loop() -> TickLoop:
    """
    Return ``run_ticks`` compiled with numba (compiled or loaded at the first call).

    The core's functions stay ordinary Python functions; numba is only told to compile (or
    inline) them where the compiled loop calls them.

    :return: the compiled loop, with the signature of ``run_ticks``
    :raises ImportError: if numba is not installed
    """
    global _compiled, _loop
    if not available():
        raise ImportError('the compiled loop needs numba: pip install direct_str_ros[fast]')
    if _compiled is None:
        inlined, called = _compiled_functions()
        for function in inlined:
            _inline(function)
        for function in called:
            register_jitable(function)
        # read when caching is enabled, i.e. by the decorations below
        numba.config.CACHE_DIR = str(cache_directory())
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
