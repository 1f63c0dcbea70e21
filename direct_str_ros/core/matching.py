"""
The matching equations: the ideal gains that make the plant behave like the model.

Substituting ``u = k_y*y + k_r*r`` into ``dy/dt = a*y + b*u`` and matching
``dy_m/dt = a_m*y_m + b_m*r`` gives ``a + b*k_y = a_m`` and ``b*k_r = b_m``. These gains
exist for analysis and interpretation only: the controller never computes them.
"""


def ideal_gains(a: float, b: float, a_m: float, b_m: float) -> tuple[float, float]:
    """
    Return ``(k_y*, k_r*) = ((a_m - a)/b, b_m/b)``.

    :param a: the plant coefficient
    :param b: the plant input gain, nonzero
    :param a_m: the reference-model coefficient
    :param b_m: the reference-model input gain
    :return: the ideal feedback and feedforward gains
    """
    if b == 0.0:
        raise ValueError('b = 0: no gains match the reference model (plant not controllable)')
    return (a_m - a) / b, b_m / b
