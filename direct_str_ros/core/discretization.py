"""
Exact zero-order-hold discretization of a scalar linear system.

For ``dx/dt = a*x + b*v`` with ``v`` held constant over a step of length ``h``, the exact
solution is ``x(t + h) = phi*x(t) + gamma*v`` with ``phi = exp(a*h)`` and
``gamma = b*(exp(a*h) - 1)/a`` (``b*h`` when ``a = 0``). The plant and the reference model
both use it, so neither carries a numerical-integration error.
"""

import math


def zoh_coefficients(a: float, b: float, h: float) -> tuple[float, float]:
    """
    Return ``(phi, gamma)`` of the exact discretization of ``dx/dt = a*x + b*v``.

    A plain function of floats, so that the offline loop can compile it with numba (hence
    the constant error message).

    :param a: the system coefficient
    :param b: the input coefficient
    :param h: the step length in seconds, >= 0
    :return: ``(exp(a*h), b*(exp(a*h) - 1)/a)``, with the ``a -> 0`` limit ``b*h``
    :raises ValueError: if ``h < 0``
    """
    if h < 0.0:
        raise ValueError('the step length h must be >= 0')
    phi = math.exp(a * h)
    # expm1 keeps full precision when a*h is small (fast sampling, slow poles).
    gamma = b * h if a == 0.0 else b * math.expm1(a * h) / a
    return phi, gamma


def zoh_step(a: float, b: float, x: float, v: float, h: float) -> float:
    """
    Advance ``x`` exactly by ``h`` seconds under ``dx/dt = a*x + b*v`` with ``v`` held.

    :param a: the system coefficient
    :param b: the input coefficient
    :param x: the state at the start of the step
    :param v: the input, held over the step
    :param h: the step length in seconds, >= 0
    :return: the state at the end of the step
    """
    phi, gamma = zoh_coefficients(a, b, h)
    return phi * x + gamma * v
