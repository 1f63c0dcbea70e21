"""
Strictly proper linear systems of any order: a transfer function, its realization, its step.

A plant or a reference model of order ``n`` is given by its transfer function

::

    G(s) = (c_1 s^(n-1) + ... + c_n) / (s^n + d_1 s^(n-1) + ... + d_n)

written as ``numerator = [c_1, ..., c_n]`` (highest power first, leading zeros allowed for
a relative degree above one) and ``denominator = [d_1, ..., d_n]`` (the monic polynomial
without its leading 1). The first-order ``dy/dt = a*y + b*u`` is ``numerator = [b]``,
``denominator = [-a]``.

The realization is the observer canonical form, whose first state is the output: ``y = x_1``
whatever the coefficients, so a schedule that changes the coefficients keeps ``y``
continuous (the other states are the partial sums of the observer form, which the new
coefficients continue from). The exact zero-order-hold step ``x+ = Phi x + Gamma u`` is the
top of ``expm([[A, B], [0, 0]] * h)``, computed by scipy's matrix exponential (Al-Mohy and
Higham's scaling and squaring with Pade approximants, which keeps badly scaled matrices
exact to rounding); the state is scaled by the poles' magnitudes first (a diagonal
similarity, undone exactly afterwards), so a fast element such as an actuator with
``wn = 1e8`` rad/s beside a slow plant pole does not make the matrix badly scaled. No rclpy.
"""

from dataclasses import dataclass
from typing import Sequence

from direct_str_ros.core.validation import ParameterError, require_finite_sequence
import numpy as np


@dataclass(frozen=True)
class TransferFunction:
    """
    A strictly proper transfer function of order ``len(denominator)``.

    :param numerator: ``[c_1, ..., c_n]``, highest power of ``s`` first
    :param denominator: ``[d_1, ..., d_n]`` of the monic ``s^n + d_1 s^(n-1) + ... + d_n``
    """

    numerator: Sequence[float]
    denominator: Sequence[float]

    def __post_init__(self) -> None:
        """Check the rules; raise :class:`ValueError` naming the first one broken."""
        numerator = require_finite_sequence('numerator', self.numerator)
        denominator = require_finite_sequence('denominator', self.denominator)
        if not denominator:
            raise ValueError('the denominator must have at least one coefficient (order >= 1)')
        if len(numerator) != len(denominator):
            raise ValueError(
                f'the numerator {list(numerator)} must have as many coefficients as the '
                f'denominator {list(denominator)} (a strictly proper system of order '
                f'{len(denominator)}: pad with leading zeros)')
        if all(value == 0.0 for value in numerator):
            raise ValueError(f'the numerator {list(numerator)} is zero: the input has no effect')
        object.__setattr__(self, 'numerator', numerator)
        object.__setattr__(self, 'denominator', denominator)

    @property
    def order(self) -> int:
        """Return the order ``n``."""
        return len(self.denominator)

    def poles(self) -> np.ndarray:
        """
        Return the roots of the denominator.

        :return: the ``n`` poles, complex
        """
        return np.roots((1.0,) + tuple(self.denominator)).astype(complex)

    def is_stable(self) -> bool:
        """
        Return whether every pole lies in the open left half plane.

        :return: True for a stable system
        """
        return bool(np.all(self.poles().real < 0.0))

    def dc_gain(self) -> float:
        """
        Return ``G(0) = c_n / d_n`` (infinite for a pole at the origin).

        :return: the static gain
        """
        if self.denominator[-1] == 0.0:
            return float('inf') if self.numerator[-1] != 0.0 else float('nan')
        return self.numerator[-1] / self.denominator[-1]

    def relative_degree(self) -> int:
        """
        Return the relative degree: the order minus the numerator's degree.

        :return: at least 1
        """
        leading_zeros = next(i for i, value in enumerate(self.numerator) if value != 0.0)
        return 1 + leading_zeros


def first_order(a: float, b: float) -> TransferFunction:
    """
    Return ``b / (s - a)``: the lesson's ``dy/dt = a*y + b*u``.

    :param a: the pole
    :param b: the input gain
    :return: the transfer function
    """
    return TransferFunction((b,), (-a,))


def check_stable(name: str, system: TransferFunction) -> None:
    """
    Raise :class:`ParameterError` for ``name`` unless every pole is in the open left half plane.

    :param name: the parameter that gave the denominator
    :param system: the system
    """
    poles = system.poles()
    unstable = [complex(p) for p in poles if p.real >= 0.0]
    if unstable:
        shown = ', '.join(f'{p.real:.6g}{p.imag:+.6g}j' if p.imag else f'{p.real:.6g}'
                          for p in unstable)
        raise ParameterError(name, list(system.denominator),
                             f'must be stable: poles {shown} are not in the open left half '
                             'plane')


def realization(system: TransferFunction) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return ``(A, B, C)`` of the observer canonical form, in which ``y = x_1``.

    ``A`` has ``-d`` in its first column and ones on its superdiagonal, ``B`` is the
    numerator, ``C = [1, 0, ..., 0]``.

    :param system: the transfer function
    :return: ``A`` (n x n), ``B`` (n), ``C`` (n)
    """
    n = system.order
    a = np.zeros((n, n))
    a[:, 0] = -np.asarray(system.denominator)
    a[np.arange(n - 1), np.arange(1, n)] = 1.0
    c = np.zeros(n)
    c[0] = 1.0
    return a, np.asarray(system.numerator, dtype=float), c


def series(first: tuple[np.ndarray, np.ndarray, np.ndarray],
           second: tuple[np.ndarray, np.ndarray, np.ndarray]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the series connection ``u -> first -> second -> y``, with ``second``'s states first.

    Putting the last element's states first keeps its output ``y = x_1`` the first state of
    the whole when ``second`` is an observer form (the plant behind an actuator).

    :param first: ``(A1, B1, C1)`` of the element that takes ``u``
    :param second: ``(A2, B2, C2)`` of the element that gives ``y``
    :return: ``(A, B, C)`` of the connection
    """
    a1, b1, c1 = first
    a2, b2, c2 = second
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.zeros((n1 + n2, n1 + n2))
    a[:n2, :n2] = a2
    a[:n2, n2:] = np.outer(b2, c1)
    a[n2:, n2:] = a1
    b = np.concatenate([np.zeros(n2), b1])
    c = np.concatenate([c2, np.zeros(n1)])
    return a, b, c


def zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return ``(Phi, Gamma)`` of the exact zero-order-hold step of ``dx/dt = A x + B u``.

    The augmented matrix ``M = [[A, B], [0, 0]] * h`` is balanced first (``M = D M_b D^-1``
    with ``D`` diagonal of powers of two, so the similarity adds no rounding), the
    exponential taken of ``M_b`` and scaled back: ``expm(M) = D expm(M_b) D^-1``.

    :param a: ``A``, n x n
    :param b: ``B``, n
    :param h: the step, seconds, >= 0
    :return: ``Phi = expm(A h)`` (n x n) and ``Gamma = int_0^h expm(A s) ds B`` (n)
    :raises ValueError: if ``h < 0`` or the step is not finite
    """
    if not h >= 0.0:
        raise ValueError(f'the step length h = {h!r} must be >= 0')
    import scipy.linalg  # here: 0.2 s to import, and a first-order plant never needs it

    n = a.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n] = a * h
    augmented[:n, n] = b * h
    balanced, (scale, _) = scipy.linalg.matrix_balance(augmented, permute=False, separate=True)
    exponential = scipy.linalg.expm(balanced) * scale[:, None] / scale[None, :]
    phi = exponential[:n, :n]
    gamma = exponential[:n, n]
    if not (np.all(np.isfinite(phi)) and np.all(np.isfinite(gamma))):
        raise ValueError(f'the exact step of length {h!r} s is not finite (poles too fast '
                         'or unstable over the step)')
    return phi, gamma
