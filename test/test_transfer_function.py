"""Plants and models of any order: realization and exact steps against independent oracles."""

import math

from direct_str_ros.core.transfer_function import (
    check_stable, first_order, realization, series, TransferFunction, zoh)
from direct_str_ros.core.validation import ParameterError
import numpy as np
import pytest
import scipy.signal


def oracle_step(numerator, denominator, h):
    """Return the ZOH step of the transfer function from scipy, in its own coordinates."""
    system = scipy.signal.cont2discrete(
        scipy.signal.tf2ss(np.trim_zeros(np.asarray(numerator), 'f'), [1.0] + list(denominator)),
        h, method='zoh')
    return system


def simulate(phi, gamma, c, x0, inputs):
    """Return the outputs of ``x+ = phi x + gamma u``, ``y = c x`` (a plain recursion)."""
    x, outputs = np.array(x0, dtype=float), []
    for u in inputs:
        x = phi @ x + gamma * u
        outputs.append(float(c @ x))
    return np.array(outputs)


@pytest.mark.parametrize('numerator, denominator', [
    ((1.2,), (0.6,)),
    ((0.0, 1.0), (1.0, 0.0)),                 # the DC motor 1/(s(s+1))
    ((0.0, 2.0), (3.0, 2.0)),                 # 2/((s+1)(s+2))
    ((1.0, 0.5, 4.0), (2.0, 3.0, 1.5)),       # a third order with zeros
    ((0.0, 0.0, 6.0), (6.0, 11.0, 6.0)),      # 6/((s+1)(s+2)(s+3))
])
def test_the_exact_step_drives_the_output_as_scipy_discretization_does(numerator, denominator):
    h = 0.5
    a, b, c = realization(TransferFunction(numerator, denominator))
    phi, gamma = zoh(a, b, h)
    inputs = np.sin(0.3 * np.arange(60)) + (np.arange(60) % 17 > 8)
    ours = simulate(phi, gamma, c, np.zeros(len(denominator)), inputs)
    ad, bd, cd, _, _ = oracle_step(numerator, denominator, h)
    theirs = simulate(ad, bd[:, 0], cd[0], np.zeros(len(denominator)), inputs)
    np.testing.assert_allclose(ours, theirs, rtol=0.0, atol=1e-12 * max(1.0, np.abs(theirs).max()))


def test_the_output_is_the_first_state_and_the_first_order_case_is_the_lessons():
    a, b, c = realization(first_order(-0.6, 1.2))
    assert a.tolist() == [[-0.6]] and b.tolist() == [1.2] and c.tolist() == [1.0]
    phi, gamma = zoh(a, b, 0.002)
    assert phi[0, 0] == pytest.approx(math.exp(-0.6 * 0.002), rel=1e-15)
    assert gamma[0] == pytest.approx(1.2 * math.expm1(-0.0012) / -0.6, rel=1e-14)


def test_a_fast_actuator_in_series_vanishes():
    plant = realization(first_order(-0.6, 1.2))
    for wn in (1e4, 1e6):
        actuator = realization(TransferFunction((0.0, wn * wn), (2.0 * wn, wn * wn)))
        a, b, c = series(actuator, plant)
        phi, gamma = zoh(a, b, 0.01)
        assert c.tolist() == [1.0, 0.0, 0.0]
        # y row: the actuator has settled within the step; what is left is the plant's step
        assert phi[0, 0] == pytest.approx(math.exp(-0.006), rel=1e-14)
        assert gamma[0] == pytest.approx(1.2 * math.expm1(-0.006) / -0.6, rel=200.0 / wn)


def test_the_rules_name_the_value():
    with pytest.raises(ValueError, match='as many coefficients'):
        TransferFunction((1.0,), (1.0, 2.0))
    with pytest.raises(ValueError, match='is zero'):
        TransferFunction((0.0, 0.0), (1.0, 2.0))
    with pytest.raises(ParameterError, match=r"'denominator' .* poles 0 are not in the open"):
        check_stable('denominator', TransferFunction((0.0, 1.0), (1.0, 0.0)))
    check_stable('denominator', TransferFunction((0.0, 2.0), (3.0, 2.0)))
    assert TransferFunction((0.0, 0.0, 6.0), (6.0, 11.0, 6.0)).relative_degree() == 3
    assert TransferFunction((0.0, 2.0), (3.0, 2.0)).dc_gain() == 1.0
