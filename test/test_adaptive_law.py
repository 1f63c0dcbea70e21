"""The direct adaptive law: the update against a hand-computed step, signs, guards."""

import math

from direct_str_ros.core.adaptive_law import (
    AdaptiveLawConfig, clamp_integration_step, control, DirectAdaptiveLaw, gain_rate,
    integrate_gains, LawSettings, MAX_STEP_PERIODS)
from direct_str_ros.core.discretization import zoh_step
from direct_str_ros.core.matching import ideal_gains
from direct_str_ros.core.validation import ParameterError
import pytest


def test_one_step_by_hand():
    law = DirectAdaptiveLaw(AdaptiveLawConfig(
        gamma_y=2.0, gamma_r=0.5, sign_b=1, initial_gain_y=0.1, initial_gain_r=0.4))
    # y = 1.2, r = 0.8, y_m = 1.0: e = 0.2; u = 0.1*1.2 + 0.4*0.8 = 0.44
    # dk_y = -1*2.0*1.2*0.2*0.01 = -0.0048; dk_r = -1*0.5*0.8*0.2*0.01 = -0.0008
    step = law.step(1.2, 0.8, 1.0, 0.01)
    assert step.control == pytest.approx(0.44, abs=1e-15)
    assert step.tracking_error == pytest.approx(0.2, abs=1e-15)
    assert step.gain_y == pytest.approx(0.1 - 0.0048, abs=1e-15)
    assert step.gain_r == pytest.approx(0.4 - 0.0008, abs=1e-15)
    assert step.adapted
    assert law.gains == (step.gain_y, step.gain_r)


def test_negative_control_direction_reverses_the_update():
    up = DirectAdaptiveLaw(AdaptiveLawConfig(sign_b=1)).gain_rate(1.0, 2.0, 0.5)
    down = DirectAdaptiveLaw(AdaptiveLawConfig(sign_b=-1)).gain_rate(1.0, 2.0, 0.5)
    assert up == (-0.75, -1.5)
    assert down == (0.75, 1.5)


def largest_lyapunov_growth(a, b, sign_b, h=1e-4, steps=20000):
    """
    Simulate the loop; return the largest one-step increase of V and V's total change.

    V = e^2/2 + |b|/2 * sum(k~^2/gamma); in continuous time dV/dt = a_m e^2 <= 0, so with
    exact sampling of the plant and the model V may grow only by O(h^2) per step.
    """
    a_m, b_m = -1.5, 1.5
    law = DirectAdaptiveLaw(AdaptiveLawConfig(gamma_y=1.5, gamma_r=1.5, sign_b=sign_b))
    star_y, star_r = ideal_gains(a, b, a_m, b_m)

    def lyapunov(y, y_m):
        k_y, k_r = law.gains
        return 0.5 * (y - y_m) ** 2 + 0.5 * abs(b) * (
            (k_y - star_y) ** 2 / 1.5 + (k_r - star_r) ** 2 / 1.5)

    y = y_m = 0.0
    start = previous = lyapunov(y, y_m)
    growth = 0.0
    for k in range(steps):
        r = 1.0 + 0.35 * math.sin(0.6 * k * h)
        u = law.step(y, r, y_m, h).control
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
    law = DirectAdaptiveLaw(AdaptiveLawConfig(initial_gain_y=0.5, initial_gain_r=0.25))
    step = law.step(1e200, 1.0, -1e200, 1.0)
    assert not step.adapted
    assert law.gains == (0.5, 0.25)


def test_the_law_is_plain_functions_of_numbers_that_the_class_calls():
    settings = AdaptiveLawConfig(gamma_y=2.0, gamma_r=0.5, sign_b=-1).settings()
    assert settings[:3] == (-1.0, 2.0, 0.5)
    assert isinstance(settings, LawSettings)
    assert control(0.1, 0.4, 1.2, 0.8) == 0.1 * 1.2 + 0.4 * 0.8
    assert gain_rate(settings, 0.1, 0.4, 1.2, 0.8, 0.2) == (2.0 * 1.2 * 0.2, 0.5 * 0.8 * 0.2)
    assert integrate_gains(settings, 0.1, 0.4, 1.2, 0.8, 0.2, 0.01, 0) == (
        0.1 + 2.0 * 1.2 * 0.2 * 0.01, 0.4 + 0.5 * 0.8 * 0.2 * 0.01, True)
    assert integrate_gains(settings, 0.1, 0.4, 1e300, 0.8, 1e300, 1.0, 0) == (0.1, 0.4, False)


def test_reset_restores_initial_gains_and_reconfigure_keeps_them():
    law = DirectAdaptiveLaw(AdaptiveLawConfig(initial_gain_y=0.3))
    law.step(1.0, 1.0, 0.0, 0.1)
    adapted = law.gains
    law.reconfigure(AdaptiveLawConfig(gamma_y=3.0, initial_gain_y=0.3))
    assert law.gains == adapted
    law.reset()
    assert law.gains == (0.3, 0.0)


def test_integration_step_is_clamped_against_stalls():
    assert clamp_integration_step(0.0021, 0.002) == 0.0021
    assert clamp_integration_step(5.0, 0.002) == MAX_STEP_PERIODS * 0.002
    assert clamp_integration_step(-1.0, 0.002) == 0.0


@pytest.mark.parametrize('kwargs, name', [
    ({'gamma_y': 0.0}, 'gamma_y'), ({'gamma_r': -1.0}, 'gamma_r'),
    ({'gamma_y': math.inf}, 'gamma_y'), ({'sign_b': 0}, 'sign_b'), ({'sign_b': 2}, 'sign_b'),
    ({'sign_b': True}, 'sign_b'), ({'initial_gain_r': math.nan}, 'initial_gain_r'),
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
