"""The direct self-tuner of Astrom and Wittenmark (Algorithm 3.3), against independent oracles."""

import math

from direct_str_ros.core.direct_str import (
    covariance_summary, DEFAULT_DESIGN_RATE_HZ, design_rate_advice, desired_response,
    DirectStrConfig, str_applied, str_state, str_step)
from direct_str_ros.core.validation import ParameterError
import numpy as np
import pytest
import scipy.signal

H = 0.5  # Example 3.7: the DC motor 1/(s(s+1)) sampled at h = 0.5 s


def motor():
    """Return ``(B, A)`` of the sampled motor in powers of q, from scipy's ZOH."""
    numerator, denominator, _ = scipy.signal.cont2discrete(([1.0], [1.0, 1.0, 0.0]), H,
                                                           method='zoh')
    return np.trim_zeros(np.ravel(numerator), 'f'), np.ravel(denominator)


def model_poles():
    """Return A_m from the continuous poles with zeta = 0.7, omega = 1, sampled at H."""
    omega, zeta = 1.0, 0.7
    poles = np.exp(H * np.roots([1.0, 2.0 * zeta * omega, omega * omega]))
    return np.real(np.poly(poles))


def indirect_design(b, a, a_m):
    """
    Solve the Diophantine equation ``A R' + b0 S = A_o A_m`` (A_o = 1) for the true plant.

    Every zero is cancelled: ``R = R' B/b0`` with ``R'`` monic of degree 0 and ``S = s0 q +
    s1``. Matching the coefficients of q^2, q^1, q^0 gives a linear system in ``(r', s0,
    s1)``. The direct self-tuner estimates ``b0 R`` and ``b0 S``, so its ratios are ``r1/r0 =
    b1/b0``, ``s_i/r0 = s_i`` and ``t0/r0 = A_m(1)/b0``.
    """
    b0 = b[0]
    # unknowns x = (r'_0, s0, s1):  r'_0 * A + b0 * (s0 q + s1) = A_m
    matrix = np.array([[a[0], 0.0, 0.0], [a[1], b0, 0.0], [a[2], 0.0, b0]])
    r_prime, s0, s1 = np.linalg.solve(matrix, a_m)
    r = r_prime * b / b0
    return r[1] / r[0], s0 / r[0], s1 / r[0], np.sum(a_m) / b0 / r[0]


def run(config, steps, command, limit=math.inf, adapt=True):
    """Run the self-tuner on the sampled motor (a plain difference equation); return traces."""
    b, a = motor()
    settings, state = config.settings(), str_state(config)
    y_hist, u_hist = [0.0, 0.0], [0.0, 0.0]
    thetas, outputs, controls, errors = [], [], [], []
    for k in range(steps):
        y = -a[1] * y_hist[-1] - a[2] * y_hist[-2] + b[0] * u_hist[-1] + b[1] * u_hist[-2]
        v, error = str_step(settings, state, y, command(k * H), adapt)
        u = min(max(v, -limit), limit)
        str_applied(settings, state, u)
        y_hist.append(y)
        u_hist.append(u)
        thetas.append(state.theta.copy())
        outputs.append(y)
        controls.append(u)
        errors.append(error)
    return np.array(thetas), np.array(outputs), np.array(controls), np.array(errors), state


def square_wave(t):
    return 1.0 if (t % 50.0) < 25.0 else -1.0


def example_config(**changes):
    a_m = model_poles()
    values = {'str_order': 2, 'str_delay': 1, 'model_denominator_q': tuple(a_m[1:]),
              'initial_parameters': (1.0, 0.0, 0.0, 0.0), 'covariance_initial': 100.0}
    values.update(changes)
    return DirectStrConfig(**values)


def test_example_3_7_converges_to_the_indirect_design_of_the_true_plant():
    b, a = motor()
    a_m = model_poles()
    assert a_m[1:] == pytest.approx([-1.3205, 0.4966], abs=1e-4)  # the book's numbers
    expected = indirect_design(b, a, a_m)
    thetas, outputs, _, _, _ = run(example_config(), int(500 / H) + 1, square_wave)
    r0, r1, s0, s1 = thetas[-1]
    t0 = 1.0 + np.sum(a_m[1:])
    ratios = (r1 / r0, s0 / r0, s1 / r0, t0 / r0)
    assert ratios == pytest.approx(expected, abs=0.01)
    assert expected == pytest.approx((0.8467, 2.6852, -1.0321, 1.6531), abs=2e-3)
    # y follows the desired response q A_m(1)/A_m u_c in the last period
    desired = scipy.signal.lfilter([0.0, np.sum(a_m)], a_m,
                                   [square_wave(k * H) for k in range(len(outputs))])
    assert np.max(np.abs(outputs[-100:] - desired[-100:])) < 1e-2


def plain_rls(config, phis, outputs):
    """Recursive least squares with forgetting, written from the textbook equations."""
    theta = np.array(config.initial_parameters, dtype=float)
    p = config.covariance_initial * np.eye(len(theta))
    lam = config.forgetting
    history = []
    for phi, y in zip(phis, outputs):
        k = p @ phi / (lam + phi @ p @ phi)
        theta = theta + k * (y - phi @ theta)
        p = (p - np.outer(k, phi @ p)) / lam
        history.append(theta.copy())
    return np.array(history)


def test_the_estimator_agrees_with_a_plain_rls_on_filtered_signals():
    config = example_config(forgetting=0.98, leading_coefficient_min=1e-9)
    thetas, outputs, controls, _, _ = run(config, 400, square_wave)
    # the regressor rebuilt here: u_f = u/(A_o A_m), y_f = y/(A_o A_m), lags d0 = 1
    a_m = np.concatenate([[1.0], config.model_denominator_q])
    u_f = scipy.signal.lfilter([1.0], a_m, controls)
    y_f = scipy.signal.lfilter([1.0], a_m, outputs)
    phis = [np.array([u_f[k - 1] if k >= 1 else 0.0, u_f[k - 2] if k >= 2 else 0.0,
                      y_f[k - 1] if k >= 1 else 0.0, y_f[k - 2] if k >= 2 else 0.0])
            for k in range(len(outputs))]
    reference = plain_rls(config, phis, outputs)
    np.testing.assert_allclose(thetas, reference, rtol=0.0, atol=1e-12)


def test_the_covariance_stays_bounded_under_forgetting_without_excitation():
    config = example_config(forgetting=0.9, covariance_max=1e3)
    _, _, _, _, state = run(config, 2000, lambda t: 0.0)  # nothing excites the loop
    trace, smallest = covariance_summary(state)
    assert trace <= 1e3 * 4 * (1 + 1e-12)
    assert smallest > 0.0
    unbounded = example_config(forgetting=0.9, covariance_max=1e300)
    _, _, _, _, state = run(unbounded, 200, lambda t: 0.0)
    assert covariance_summary(state)[0] > 1e8  # what the bound prevents


def test_r0_is_kept_off_zero_on_the_side_of_sign_b():
    config = example_config(initial_parameters=(-5.0, 0.0, 0.0, 0.0), sign_b=-1,
                            leading_coefficient_min=0.5)
    thetas, _, _, _, _ = run(config, 200, square_wave)
    assert np.all(thetas[:, 0] <= -0.5)  # the true b0 > 0 is on the other side: r0 stays put


def test_anti_windup_the_controller_state_is_the_limited_control():
    limited = run(example_config(), 600, square_wave, limit=0.5)
    controls = limited[2]
    assert np.max(np.abs(controls)) <= 0.5
    assert np.mean(np.abs(controls) == 0.5) > 0.05  # the limit was active
    # with the applied controls in its state, the loop still converges and tracks
    thetas = limited[0]
    assert np.all(np.isfinite(thetas))
    outputs = limited[1]
    assert abs(outputs[-1] - square_wave((len(outputs) - 1) * H)) < 0.05


def test_frozen_estimation_keeps_the_parameters():
    thetas, _, _, errors, _ = run(example_config(), 50, square_wave, adapt=False)
    assert np.all(thetas == np.array([1.0, 0.0, 0.0, 0.0]))
    assert np.any(errors != 0.0)


@pytest.mark.parametrize('changes, match', [
    ({'str_order': 0}, "'str_order' = 0 .* whole number in 1..10"),
    ({'model_denominator_q': (-1.3205,)}, 'must have str_order = 2 coefficients'),
    ({'model_denominator_q': (-2.5, 1.5)}, 'must be stable'),
    ({'str_delay': 2}, "'observer_q' = \\[\\] .* str_delay - 1 = 1"),
    ({'forgetting': 0.0}, "'forgetting' = 0.0 .* \\(0, 1\\]"),
    ({'forgetting': 1.5}, "'forgetting' = 1.5"),
    ({'covariance_initial': -1.0}, "'covariance_initial'"),
    ({'initial_parameters': (1.0, 0.0)}, 'must have 2\\*str_order = 4 entries'),
    ({'initial_parameters': (0.0, 0.0, 0.0, 0.0)}, 'r0 must be at least'),
    ({'leading_coefficient_min': 0.0}, "'leading_coefficient_min'"),
])
def test_each_rule_is_refused_with_its_reason(changes, match):
    with pytest.raises(ParameterError, match=match):
        example_config(**changes)


def test_parameter_labels():
    assert example_config().parameter_names == ('r0', 'r1', 's0', 's1')


# -- what A_m asks of the closed loop at a rate -------------------------------------------

def test_the_default_desired_response_is_example_3_7s_at_its_sample_period():
    # the book designs A_m for omega_n = 1 rad/s and zeta = 0.7, sampled at h = 0.5 s
    omega, zeta = desired_response(DirectStrConfig().model_denominator_q, 1.0 / H)
    assert (omega, zeta) == (pytest.approx(1.0, abs=1e-3), pytest.approx(0.7, abs=1e-3))
    assert DEFAULT_DESIGN_RATE_HZ == 1.0 / H


def test_the_same_polynomial_at_another_rate_asks_for_a_faster_loop():
    # the book's design equations in reverse: the poles of s^2 + 2 zeta omega s + omega^2
    # sampled at h are exp(s h); A_m built from them gives back omega and zeta at 1 / h
    for omega, zeta, rate in ((1.0, 0.7, 2.0), (250.0, 0.7, 500.0), (3.0, 1.0, 50.0)):
        s = np.roots([1.0, 2 * zeta * omega, omega ** 2]).astype(complex)
        a_m = np.real(np.poly(np.exp(s / rate)))[1:]
        assert desired_response(a_m, rate) == (pytest.approx(omega, rel=1e-6),
                                               pytest.approx(zeta, rel=1e-6))
    # one polynomial, two rates: the same poles in z are that many times faster in s
    default = DirectStrConfig().model_denominator_q
    assert desired_response(default, 500.0)[0] == pytest.approx(
        250 * desired_response(default, 2.0)[0])


def test_a_deadbeat_root_is_infinitely_fast():
    assert desired_response((-0.5, 0.0), 2.0) == (pytest.approx(2 * math.log(2)), 1.0)
    omega, zeta = desired_response((0.0,), 2.0)
    assert omega == math.inf and math.isnan(zeta)


def test_the_default_a_m_at_another_rate_is_advised_against_and_nothing_else_is():
    default = {'model_denominator_q': list(DirectStrConfig().model_denominator_q)}
    assert design_rate_advice({**default, 'rate_hz': 2.0}) is None  # its design rate
    assert design_rate_advice({'model_denominator_q': [-1.9, 0.905], 'rate_hz': 500.0}) is None
    advice = design_rate_advice({**default, 'rate_hz': 500.0})
    omega = desired_response(default['model_denominator_q'], 500.0)[0]  # 250 rad/s
    assert f'asks for omega_n = {omega:.3g} rad/s' in advice and omega == pytest.approx(250, 1e-3)
