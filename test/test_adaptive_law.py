"""The direct adaptive law: the update against a hand-computed step, signs, guards, any length."""

import math

from direct_str_ros.core.adaptive_law import (
    AdaptiveLawConfig, clamp_integration_step, CONDITIONAL_ANTI_WINDUP, control, gain_rate,
    integrate_gains, LawSettings, MAX_STEP_PERIODS, NO_ANTI_WINDUP, NO_LEAKAGE)
from direct_str_ros.core.controller import ADAPTED, AdaptiveController, ControllerConfig
from direct_str_ros.core.discretization import zoh_step
from direct_str_ros.core.matching import ideal_gains
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.offline import compiled_loop
from direct_str_ros.offline.sampled_loop import scenario_from_parameters, simulate
import numpy as np
import pytest


def controller(law: AdaptiveLawConfig) -> AdaptiveController:
    """Return the controller's tick with this law and no actuator limits: the law alone."""
    return AdaptiveController(ControllerConfig(law=law), period=0.01)


def test_one_step_by_hand():
    tick = controller(AdaptiveLawConfig(
        gamma_y=2.0, gamma_r=0.5, sign_b=1, initial_gain_y=0.1, initial_gain_r=0.4))
    # y = 1.2, r = 0.8, y_m = 1.0: e = 0.2; u = 0.1*1.2 + 0.4*0.8 = 0.44
    # dk_y = -1*2.0*1.2*0.2*0.01 = -0.0048; dk_r = -1*0.5*0.8*0.2*0.01 = -0.0008
    u, e, saturation, adaptation = tick.update(1.2, 0.8, 1.0, 0.01, True)
    assert u == pytest.approx(0.44, abs=1e-15)
    assert e == pytest.approx(0.2, abs=1e-15)
    assert tick.gains[0] == pytest.approx(0.1 - 0.0048, abs=1e-15)
    assert tick.gains[1] == pytest.approx(0.4 - 0.0008, abs=1e-15)
    assert (saturation, adaptation) == (0, ADAPTED)


def test_negative_control_direction_reverses_the_update():
    theta, phi = np.zeros(2), np.array([1.0, 2.0])
    up = gain_rate(AdaptiveLawConfig(sign_b=1).settings(), theta, phi, 0.5)
    down = gain_rate(AdaptiveLawConfig(sign_b=-1).settings(), theta, phi, 0.5)
    assert list(up) == [-0.75, -1.5]
    assert list(down) == [0.75, 1.5]


def largest_lyapunov_growth(a, b, sign_b, h=1e-4, steps=20000):
    """
    Simulate the loop; return the largest one-step increase of V and V's total change.

    V = e^2/2 + |b|/2 * sum(k~^2/gamma); in continuous time dV/dt = a_m e^2 <= 0, so with
    exact sampling of the plant and the model V may grow only by O(h^2) per step.
    """
    a_m, b_m = -1.5, 1.5
    tick = controller(AdaptiveLawConfig(gamma_y=1.5, gamma_r=1.5, sign_b=sign_b))
    star_y, star_r = ideal_gains(a, b, a_m, b_m)

    def lyapunov(y, y_m):
        k_y, k_r = tick.gains
        return 0.5 * (y - y_m) ** 2 + 0.5 * abs(b) * (
            (k_y - star_y) ** 2 / 1.5 + (k_r - star_r) ** 2 / 1.5)

    y = y_m = 0.0
    start = previous = lyapunov(y, y_m)
    growth = 0.0
    for k in range(steps):
        r = 1.0 + 0.35 * math.sin(0.6 * k * h)
        u = tick.update(y, r, y_m, h, True)[0]
        y, y_m = zoh_step(a, b, y, u, h), zoh_step(a_m, b_m, y_m, r, h)
        value = lyapunov(y, y_m)
        growth = max(growth, value - previous)
        previous = value
    return growth, previous - start


@pytest.mark.parametrize('a, b', [(-0.6, 1.2), (0.5, 2.0), (-1.0, -0.8)])
def test_lyapunov_function_does_not_grow(a, b):
    h = 1e-4
    growth, change = largest_lyapunov_growth(a, b, 1 if b > 0 else -1, h)
    assert growth <= 10 * h * h
    assert change < 0.0


def test_wrong_control_direction_makes_the_lyapunov_function_grow():
    h = 1e-4
    growth, change = largest_lyapunov_growth(-0.6, 1.2, -1, h, steps=5000)
    assert growth > 1000 * h * h
    assert change > 0.0


def test_non_finite_update_is_discarded_and_gains_stay_finite():
    theta = AdaptiveLawConfig(initial_gain_y=0.5, initial_gain_r=0.25).initial_theta()
    settings = AdaptiveLawConfig().settings()
    with np.errstate(over='ignore', invalid='ignore'):
        assert not integrate_gains(settings, theta, np.array([1e200, 1.0]), 2e200, 1.0, 0)
    assert list(theta) == [0.5, 0.25]


def test_the_law_is_plain_functions_of_numbers_and_arrays():
    settings = AdaptiveLawConfig(gamma_y=2.0, gamma_r=0.5, sign_b=-1).settings()
    assert isinstance(settings, LawSettings)
    assert settings.sign_b == -1.0 and list(settings.gamma) == [2.0, 0.5]
    assert settings.adapt is True and AdaptiveLawConfig(adapt=False).settings().adapt is False
    theta, phi = np.array([0.1, 0.4]), np.array([1.2, 0.8])
    assert control(theta, phi) == 0.1 * 1.2 + 0.4 * 0.8
    assert control(theta, (1.2, 0.8)) == 0.1 * 1.2 + 0.4 * 0.8  # a tuple regressor too
    assert list(gain_rate(settings, theta, phi, 0.2)) == [2.0 * 1.2 * 0.2, 0.5 * 0.8 * 0.2]
    assert integrate_gains(settings, theta, phi, 0.2, 0.01, 0)
    assert list(theta) == [0.1 + 2.0 * 1.2 * 0.2 * 0.01, 0.4 + 0.5 * 0.8 * 0.2 * 0.01]
    before = theta.copy()
    with np.errstate(over='ignore', invalid='ignore'):
        assert not integrate_gains(settings, theta, np.array([1e300, 0.8]), 1e300, 1.0, 0)
    assert list(theta) == list(before)


def test_initial_theta_is_the_initial_gains():
    config = AdaptiveLawConfig(initial_gain_y=-0.2, initial_gain_r=0.7)
    assert list(config.initial_theta()) == [-0.2, 0.7]


def test_reset_restores_initial_gains_and_reconfigure_keeps_them():
    tick = controller(AdaptiveLawConfig(initial_gain_y=0.3))
    tick.update(1.0, 1.0, 0.0, 0.1, True)
    adapted = tick.gains
    tick.reconfigure(ControllerConfig(law=AdaptiveLawConfig(gamma_y=3.0, initial_gain_y=0.3)),
                     0.01)
    assert tick.gains == adapted
    tick.reset()
    assert tick.gains == (0.3, 0.0)


def test_integration_step_is_clamped_against_stalls():
    assert clamp_integration_step(0.0021, 0.002) == 0.0021
    assert clamp_integration_step(5.0, 0.002) == MAX_STEP_PERIODS * 0.002
    assert clamp_integration_step(-1.0, 0.002) == 0.0


@pytest.mark.parametrize('kwargs, name', [
    ({'gamma_y': 0.0}, 'gamma_y'), ({'gamma_r': -1.0}, 'gamma_r'),
    ({'gamma_y': math.inf}, 'gamma_y'), ({'sign_b': 0}, 'sign_b'), ({'sign_b': 2}, 'sign_b'),
    ({'sign_b': True}, 'sign_b'), ({'initial_gain_r': math.nan}, 'initial_gain_r'),
    ({'adapt': 'yes'}, 'adapt'), ({'adapt': 1}, 'adapt'),
])
def test_invalid_configuration_is_refused(kwargs, name):
    with pytest.raises(ParameterError) as caught:
        AdaptiveLawConfig(**kwargs)
    assert caught.value.name == name


def test_matching_equations_of_the_lesson():
    assert ideal_gains(-0.4, 2.0, -1.2, 1.8) == pytest.approx((-0.4, 0.9))
    assert ideal_gains(-0.6, 1.2, -1.5, 1.5) == pytest.approx((-0.75, 1.25))
    assert ideal_gains(-1.0, 0.8, -1.5, 1.5) == pytest.approx((-0.625, 1.875))
    with pytest.raises(ValueError):
        ideal_gains(-1.0, 0.0, -1.5, 1.5)


def test_ideal_gains_make_the_plant_the_model():
    a, b, a_m, b_m = 0.7, -1.9, -2.0, 3.0
    k_y, k_r = ideal_gains(a, b, a_m, b_m)
    assert a + b * k_y == pytest.approx(a_m)
    assert b * k_r == pytest.approx(b_m)


# -- a regressor of any length ----------------------------------------------------------------

def vector_law(gamma, low=None, high=None, sign_b=1.0, anti_windup=CONDITIONAL_ANTI_WINDUP,
               **options):
    """Return settings for a regressor of ``len(gamma)`` entries (the plain law unless told)."""
    p = len(gamma)
    values = {'leakage': NO_LEAKAGE, 'leakage_gain': 0.0, 'dead_zone': 0.0,
              'normalization': 0.0}
    values.update(options)
    return LawSettings(sign_b, np.array(gamma, dtype=float), values['leakage'],
                       values['leakage_gain'], values['dead_zone'], values['normalization'],
                       np.full(p, -math.inf) if low is None else np.array(low, dtype=float),
                       np.full(p, math.inf) if high is None else np.array(high, dtype=float),
                       anti_windup, True)


@pytest.mark.parametrize('p', [3, 4])
@pytest.mark.parametrize('sign_b', [1.0, -1.0])
def test_a_longer_regressor_follows_the_plain_formula(p, sign_b):
    rng = np.random.default_rng(p)
    gamma = rng.uniform(0.5, 3.0, p)
    law = vector_law(gamma, sign_b=sign_b)
    for _ in range(20):
        theta, phi, e = rng.normal(size=p), rng.normal(size=p), float(rng.normal())
        dt = 0.01
        u = sum(theta[i] * phi[i] for i in range(p))  # theta^T phi, term by term
        assert control(theta, phi) == u
        # d(theta_i)/dt = -sgn(b) * gamma_i * phi_i * e, and one Euler step
        expected = [theta[i] + (-sign_b * gamma[i] * phi[i] * e) * dt for i in range(p)]
        assert list(gain_rate(law, theta, phi, e)) == [
            -sign_b * gamma[i] * phi[i] * e for i in range(p)]
        assert integrate_gains(law, theta, phi, e, dt, 0)
        assert list(theta) == expected


@pytest.mark.parametrize('p', [3, 4])
def test_a_longer_regressor_normalization_and_leakage(p):
    gamma, theta, phi = np.arange(1.0, p + 1.0), np.linspace(-0.5, 0.5, p), np.ones(p) * 0.5
    normalized = vector_law(gamma, normalization=0.4, leakage=1, leakage_gain=0.3)
    m2 = 1.0 + 0.4 * sum(value * value for value in phi)
    assert gain_rate(normalized, theta, phi, 0.2) == pytest.approx(
        [-gamma[i] * phi[i] * 0.2 / m2 - 0.3 * theta[i] for i in range(p)], abs=1e-15)
    inside = vector_law(gamma, dead_zone=0.25)
    assert list(gain_rate(inside, theta, phi, 0.2)) == [0.0] * p


@pytest.mark.parametrize('p', [3, 4])
def test_a_longer_regressor_stays_in_the_projection_box(p):
    low, high = -0.5 * np.ones(p), np.linspace(0.2, 0.6, p)
    projected, plain = vector_law(np.ones(p), low, high), vector_law(np.ones(p))
    theta, free = np.zeros(p), np.zeros(p)
    same, reached_boundary = 0, False
    for k in range(5000):
        phi = np.array([math.sin(0.01 * k * (i + 1)) + (i == p - 1) for i in range(p)])
        e = 0.3 * math.cos(0.007 * k)
        assert integrate_gains(projected, theta, phi, e, 0.01, 0)
        assert np.all(low <= theta) and np.all(theta <= high), k
        if not reached_boundary:
            integrate_gains(plain, free, phi, e, 0.01, 0)
            if np.all(low <= free) and np.all(free <= high):
                assert list(theta) == list(free), k  # the plain law, to the bit
                same += 1
            else:
                reached_boundary = True
    assert same > 10 and reached_boundary
    assert np.any(theta == low) or np.any(theta == high)
    # at the boundary a rate pointing out is zeroed, one pointing in is free
    theta = high.copy()
    phi = np.ones(p)
    assert integrate_gains(projected, theta, phi, -0.5, 0.1, 0)  # wants to grow: held
    assert list(theta) == list(high)
    assert integrate_gains(projected, theta, phi, 0.5, 0.1, 0)  # wants to shrink: moves
    assert list(theta) == [high[i] - 1.0 * 1.0 * 0.5 * 0.1 for i in range(p)]


@pytest.mark.parametrize('p', [3, 4])
def test_a_longer_regressor_conditional_anti_windup(p):
    # While the control is limited (saturation +1: lowered to the upper limit) a component is
    # held when rate_i * phi_i * saturation > 0: it would push the computed control further.
    # Sigma leakage on a large theta_0 turns its rate around, so some are held, some not.
    phi = np.array([(-1.0) ** i * (i + 1.0) for i in range(p)])
    start, e, sigma, dt = np.array([2.0] + [0.0] * (p - 1)), -0.5, 1.0, 0.1
    law = vector_law(np.ones(p), leakage=1, leakage_gain=sigma)
    none = vector_law(np.ones(p), anti_windup=NO_ANTI_WINDUP, leakage=1, leakage_gain=sigma)
    rates = [-1.0 * 1.0 * phi[i] * e - sigma * start[i] for i in range(p)]
    for saturation in (1, -1):
        held = [saturation * rates[i] * phi[i] > 0.0 for i in range(p)]
        assert any(held) and not all(held)
        theta = start.copy()
        assert integrate_gains(law, theta, phi, e, dt, saturation)
        assert list(theta) == [start[i] if held[i] else start[i] + rates[i] * dt
                               for i in range(p)]
        free = start.copy()
        assert integrate_gains(none, free, phi, e, dt, saturation)
        assert list(free) == [start[i] + rates[i] * dt for i in range(p)]


# -- adapt: false in the offline loop --------------------------------------------------------

def test_the_offline_loop_honours_adapt_false():
    scenario, unused = scenario_from_parameters(
        {'controller': {'adapt': False, 'initial_gain_y': -0.5, 'initial_gain_r': 1.1}},
        duration=4.0, rate_hz=500.0)
    assert scenario.law.adapt is False and 'controller' not in unused
    run = simulate(scenario)
    assert np.all(run['gain_y'] == -0.5) and np.all(run['gain_r'] == 1.1)
    # the fixed-gain controller: u at tick k from y and r of tick k - 1 (u = 0 at tick 1)
    assert np.array_equal(run['control'][1:],
                          -0.5 * run['plant_output'][:-1] + 1.1 * run['reference'][:-1])
    adaptive = simulate(scenario_from_parameters(
        {'controller': {'initial_gain_y': -0.5, 'initial_gain_r': 1.1}}, 4.0, 500.0)[0])
    assert not np.array_equal(adaptive['gain_y'], run['gain_y'])
    if compiled_loop.available():
        compiled = compiled_loop.simulate_compiled(scenario)
        for name, values in run.items():
            assert np.array_equal(compiled[name], values), name
