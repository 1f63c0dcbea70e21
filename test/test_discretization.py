"""The exact zero-order-hold discretization against the analytic solution."""

import math

from direct_str_ros.core.discretization import zoh_coefficients, zoh_step
import pytest


@pytest.mark.parametrize('a, b, h', [(-0.6, 1.2, 0.002), (-1.5, 1.5, 0.5), (0.3, -2.0, 1.0),
                                     (-40.0, 0.1, 0.01)])
def test_step_matches_analytic_solution(a, b, h):
    x0, v = 0.7, -1.3
    equilibrium = -b * v / a
    analytic = equilibrium + (x0 - equilibrium) * math.exp(a * h)
    assert zoh_step(a, b, x0, v, h) == pytest.approx(analytic, rel=1e-13, abs=1e-15)


def test_zero_pole_is_an_integrator():
    assert zoh_coefficients(0.0, 2.0, 0.25) == (1.0, 0.5)


def test_tiny_pole_approaches_the_integrator_limit():
    phi, gamma = zoh_coefficients(-1e-12, 2.0, 0.25)
    assert phi == pytest.approx(1.0)
    assert gamma == pytest.approx(0.5, rel=1e-9)


def test_many_small_steps_equal_one_long_step():
    a, b, v = -0.9, 1.1, 0.4
    x = 0.2
    for _ in range(1000):
        x = zoh_step(a, b, x, v, 0.001)
    assert x == pytest.approx(zoh_step(a, b, 0.2, v, 1.0), rel=1e-12)


def test_negative_step_is_refused():
    with pytest.raises(ValueError, match='>= 0'):
        zoh_coefficients(-1.0, 1.0, -0.1)
