"""Robust modifications, actuator limits, anti-windup and excitation: each defining property."""

import math

from direct_str_ros.core.adaptive_law import (
    AdaptiveLawConfig, dead_zone_error, gain_rate, integrate_gains)
from direct_str_ros.core.control_limits import (
    ControlLimitsConfig, limit_control, SATURATED_HIGH, SATURATED_LOW, UNSATURATED)
from direct_str_ros.core.controller import (
    ADAPTED, AdaptiveController, controller_tick, ControllerConfig, DISCARDED, ExcitationConfig,
    FROZEN)
from direct_str_ros.core.discretization import zoh_step
from direct_str_ros.core.excitation import excitation_buffers, excitation_update
from direct_str_ros.core.validation import ParameterError
import numpy as np
import pytest


def law_tick(config):
    """Return the controller's tick with this law and no actuator limits: the law alone."""
    return AdaptiveController(ControllerConfig(law=config), period=0.01)


def rate(settings, gain_y, gain_r, y, r, e):
    """``gain_rate`` at ``theta = [k_y, k_r]``, ``phi = [y, r]``, as a tuple."""
    return tuple(gain_rate(settings, np.array([gain_y, gain_r]), np.array([y, r]), e))


def integrate(settings, gain_y, gain_r, y, r, e, dt, saturation):
    """``integrate_gains`` at ``theta = [k_y, k_r]``, ``phi = [y, r]``: ``(k_y, k_r, adapted)``."""
    theta = np.array([gain_y, gain_r])
    adapted = integrate_gains(settings, theta, np.array([y, r]), e, dt, saturation)
    return float(theta[0]), float(theta[1]), adapted


def regulate_with_output_disturbance(config, seconds=400.0, h=0.01, disturbance=0.2):
    """
    Regulate y to 0 (r = 0) while the measurement carries a constant offset.

    The classic setting in which the plain law's feedback gain drifts without bound.

    :return: k_y after each second
    """
    law = law_tick(config)
    x = y_m = 0.0
    history = []
    for k in range(round(seconds / h)):
        y = x + disturbance
        u = law.update(y, 0.0, y_m, h, True)[0]
        x, y_m = zoh_step(-1.0, 1.0, x, u, h), zoh_step(-2.0, 2.0, y_m, 0.0, h)
        if k % round(1.0 / h) == 0:
            history.append(law.gains[0])
    return history


def test_plain_law_drifts_without_bound_under_a_bounded_disturbance():
    # k_y' = -gamma*y*e ~ -gamma*d^2/(1 - k_y)^2 < 0 for ever: k_y falls like -t^(1/3)
    history = regulate_with_output_disturbance(AdaptiveLawConfig(gamma_y=1.0, gamma_r=1.0))
    assert all(later < earlier for earlier, later in zip(history[50:], history[51:]))
    assert history[-1] < history[100] - 1.0 < -2.0


@pytest.mark.parametrize('leakage, gain, settled', [('sigma', 0.1, -0.2543),
                                                    ('e_modification', 0.5, -0.3062)])
def test_leakage_keeps_the_gain_bounded_where_the_plain_law_drifts(leakage, gain, settled):
    history = regulate_with_output_disturbance(AdaptiveLawConfig(
        gamma_y=1.0, gamma_r=1.0, leakage=leakage, leakage_gain=gain))
    # sigma: the equilibrium of -y^2 - sigma*k_y = 0 with y = d/(1 - k_y)
    assert history[-1] == pytest.approx(settled, abs=1e-4)
    assert abs(history[-1] - history[-50]) < 1e-6  # settled, not drifting


def test_sigma_leakage_rate_by_hand():
    law = AdaptiveLawConfig(gamma_y=2.0, gamma_r=0.5, leakage='sigma', leakage_gain=0.1)
    # -1*2.0*1.2*0.2 - 0.1*0.3 ; -1*0.5*0.8*0.2 - 0.1*(-0.4)
    assert rate(law.settings(), 0.3, -0.4, 1.2, 0.8, 0.2) == pytest.approx(
        (-0.48 - 0.03, -0.08 + 0.04), abs=1e-15)


def test_e_modification_rate_by_hand():
    law = AdaptiveLawConfig(gamma_y=2.0, gamma_r=0.5, leakage='e_modification',
                            leakage_gain=0.5)
    # leakage 0.5*|e| = 0.5*0.2 = 0.1 times the gain
    assert rate(law.settings(), 0.3, -0.4, 1.2, 0.8, -0.2) == pytest.approx(
        (0.48 - 0.03, 0.08 + 0.04), abs=1e-15)


def test_dead_zone_does_not_adapt_inside_and_adapts_on_the_excess_outside():
    settings = AdaptiveLawConfig(dead_zone=0.05).settings()
    for e in (0.0, 0.05, -0.05, 0.03, -0.049):
        assert integrate(settings, 0.2, 0.7, 1.5, 1.0, e, 0.01, 0) == (0.2, 0.7, True)
    plain = AdaptiveLawConfig().settings()
    assert rate(settings, 0.2, 0.7, 1.5, 1.0, 0.25) == \
        rate(plain, 0.2, 0.7, 1.5, 1.0, 0.25 - 0.05)
    assert dead_zone_error(-0.25, 0.05) == -0.25 + 0.05
    assert dead_zone_error(0.25, 0.0) == 0.25


def test_normalization_divides_the_gradient_by_one_plus_nu_phi_squared():
    plain = rate(AdaptiveLawConfig().settings(), 0.0, 0.0, 2.0, 1.0, 0.3)
    normalized = rate(AdaptiveLawConfig(normalization=0.5).settings(), 0.0, 0.0, 2.0, 1.0, 0.3)
    m2 = 1.0 + 0.5 * (4.0 + 1.0)
    assert normalized == (plain[0] / m2, plain[1] / m2)


def test_projection_never_leaves_the_box_and_equals_the_plain_law_inside():
    box = {'gain_y_min': -0.5, 'gain_y_max': 0.4, 'gain_r_min': 0.1, 'gain_r_max': 1.0}

    def inside(gains):
        return -0.5 <= gains[0] <= 0.4 and 0.1 <= gains[1] <= 1.0

    projected = law_tick(AdaptiveLawConfig(initial_gain_r=0.5, **box))
    plain = law_tick(AdaptiveLawConfig(initial_gain_r=0.5))
    same, reached_boundary = 0, False
    for k in range(20000):
        y, r, y_m = 3.0 * math.sin(0.01 * k), 1.0 + math.cos(0.013 * k), 0.0
        projected.update(y, r, y_m, 0.01, True)
        assert inside(projected.gains), k
        if not reached_boundary:
            plain.update(y, r, y_m, 0.01, True)
            if inside(plain.gains):
                assert projected.gains == plain.gains, k  # the plain law, to the bit
                same += 1
            else:
                reached_boundary = True
    assert same > 10 and reached_boundary
    assert projected.gains[0] in (-0.5, 0.4) or projected.gains[1] in (0.1, 1.0)


def test_projection_zeroes_the_outward_rate_at_the_boundary():
    settings = AdaptiveLawConfig(gain_y_max=0.4, initial_gain_y=0.4).settings()
    # at k_y = max the law wants to increase k_y (y*e < 0): held; k_r moves as usual
    assert integrate(settings, 0.4, 0.0, 1.0, 1.0, -0.5, 0.1, 0) == (
        0.4, 0.0 + 1.5 * 1.0 * 0.5 * 0.1, True)
    # inward rate at the boundary: free
    new_y, _, _ = integrate(settings, 0.4, 0.0, 1.0, 1.0, 0.5, 0.1, 0)
    assert new_y == 0.4 - 1.5 * 0.5 * 0.1


@pytest.mark.parametrize('saturation, y, r, e, expected', [
    # u above its upper limit; e < 0 with y, r > 0 would raise both gains: both held
    (SATURATED_HIGH, 1.0, 1.0, -0.5, (0.2, 0.3)),
    # same direction of saturation, e > 0 lowers the gains (and u): adapted as usual
    (SATURATED_HIGH, 1.0, 1.0, 0.5, (0.2 - 1.5 * 0.5 * 0.1, 0.3 - 1.5 * 0.5 * 0.1)),
    # below the lower limit; e > 0 would lower u further: held
    (SATURATED_LOW, 1.0, 1.0, 0.5, (0.2, 0.3)),
    # y < 0 flips the feedback component: k_y rising lowers u, fine at the upper limit,
    # while k_r falling lowers it too
    (SATURATED_HIGH, -1.0, 1.0, 0.5, (0.2 + 1.5 * 0.5 * 0.1, 0.3 - 1.5 * 0.5 * 0.1)),
    (SATURATED_LOW, -1.0, 1.0, 0.5, (0.2, 0.3)),
    (UNSATURATED, 1.0, 1.0, -0.5, (0.2 + 1.5 * 0.5 * 0.1, 0.3 + 1.5 * 0.5 * 0.1)),
])
def test_conditional_anti_windup_holds_the_component_that_deepens_saturation(
        saturation, y, r, e, expected):
    settings = AdaptiveLawConfig(initial_gain_y=0.2, initial_gain_r=0.3).settings()
    gain_y, gain_r, adapted = integrate(settings, 0.2, 0.3, y, r, e, 0.1, saturation)
    assert (gain_y, gain_r) == pytest.approx(expected, abs=1e-15)
    none = AdaptiveLawConfig(anti_windup='none').settings()
    assert integrate(none, 0.2, 0.3, y, r, e, 0.1, saturation)[:2] == \
        integrate(none, 0.2, 0.3, y, r, e, 0.1, UNSATURATED)[:2]


@pytest.mark.parametrize('command, previous, dt, limits, expected', [
    (0.5, 0.0, 0.01, {}, (0.5, UNSATURATED)),
    (5.0, 0.0, 0.01, {'control_max': 2.0}, (2.0, SATURATED_HIGH)),
    (-5.0, 0.0, 0.01, {'control_min': -1.0}, (-1.0, SATURATED_LOW)),
    (1.0, 0.0, 0.01, {'control_rate_limit': 10.0}, (0.1, SATURATED_HIGH)),
    (-1.0, 0.5, 0.01, {'control_rate_limit': 10.0}, (0.4, SATURATED_LOW)),
    # position limits win over the rate limit
    (0.0, 5.0, 0.01, {'control_max': 1.0, 'control_rate_limit': 10.0}, (1.0, SATURATED_LOW)),
    (math.inf, 0.0, 0.01, {'control_max': 3.0}, (3.0, SATURATED_HIGH)),
    (math.nan, 0.7, 0.01, {'control_max': 3.0}, (0.7, UNSATURATED)),
])
def test_control_limits_by_hand(command, previous, dt, limits, expected):
    assert limit_control(ControlLimitsConfig(**limits).limits(), command, previous, dt) == \
        expected


def test_controller_tick_limits_the_control_and_reports_what_happened_to_the_gains():
    controller = AdaptiveController(ControllerConfig(
        law=AdaptiveLawConfig(initial_gain_y=1.0, initial_gain_r=1.0),
        limits=ControlLimitsConfig(control_max=1.5)), period=0.01)
    u, e, saturation, adaptation = controller.update(1.0, 1.0, 1.2, 0.01, True)
    assert (u, saturation, adaptation) == (1.5, SATURATED_HIGH, ADAPTED)
    assert e == pytest.approx(-0.2)
    assert controller.gains == (1.0, 1.0)  # both components would deepen saturation
    assert controller.update(1.0, 1.0, 0.8, 0.01, False)[3] == FROZEN
    huge = AdaptiveController(ControllerConfig(law=AdaptiveLawConfig(gamma_y=1e300)), 0.01)
    assert huge.update(1e200, 1.0, -1e200, 0.01, True)[3] == DISCARDED


def test_excitation_of_a_constant_regressor_is_zero():
    ring, window = excitation_buffers(100)
    for _ in range(250):
        level = excitation_update(ring, window, (0.8, 1.0), 0.01)
    # (1/T) int phi phi^T = [[0.64, 0.8], [0.8, 1]], rank one: eigenvalues 0 and 1.64
    assert level == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize('sinusoidal', ['reference', 'output'])
def test_excitation_of_a_sinusoid_against_a_constant(sinusoidal):
    # one of y, r = sin(w t) over whole periods, the other 1:
    # (1/T) int phi phi^T = diag(1/2, 1) or diag(1, 1/2), smallest eigenvalue 1/2
    w, dt, ticks = 2.0 * math.pi, 0.001, 2000  # a window of two periods
    ring, window = excitation_buffers(ticks)
    for k in range(3 * ticks):
        wave = math.sin(w * k * dt)
        y, r = (1.0, wave) if sinusoidal == 'reference' else (wave, 1.0)
        level = excitation_update(ring, window, np.array([y, r]), dt)
    assert level == pytest.approx(0.5, abs=1e-9)


def test_excitation_sums_are_recomputed_at_every_wrap():
    ring, window = excitation_buffers(3)
    for k in range(10):
        excitation_update(ring, window, (float(k), 1.0), 0.5)
    assert list(window[:4]) == [(49 + 64 + 81) * 0.5, (7 + 8 + 9) * 0.5, 1.5, 1.5]


@pytest.mark.parametrize('kwargs, name, rule', [
    ({'leakage': 'lots'}, 'leakage', 'must be one of'),
    ({'leakage_gain': -0.1}, 'leakage_gain', 'must be >= 0'),
    ({'dead_zone': math.nan}, 'dead_zone', 'must be finite'),
    ({'normalization': -1.0}, 'normalization', 'must be >= 0'),
    ({'gain_y_min': 1.0, 'gain_y_max': 0.0}, 'gain_y_max', 'must be greater than gain_y_min'),
    ({'gain_r_min': math.nan}, 'gain_r_min', 'must not be NaN'),
    ({'gain_r_min': 0.5}, 'initial_gain_r', 'must lie within'),
    ({'anti_windup': 'clamp'}, 'anti_windup', 'must be one of'),
])
def test_invalid_law_options_are_refused_with_the_rule(kwargs, name, rule):
    with pytest.raises(ParameterError) as caught:
        AdaptiveLawConfig(**kwargs)
    assert caught.value.name == name and rule in caught.value.rule


@pytest.mark.parametrize('make, name, rule', [
    (lambda: ControlLimitsConfig(control_min=1.0, control_max=1.0), 'control_max',
     'must be greater than control_min'),
    (lambda: ControlLimitsConfig(control_rate_limit=0.0), 'control_rate_limit', 'must be > 0'),
    (lambda: ControlLimitsConfig(control_min=math.inf), 'control_min', 'must be < inf'),
    (lambda: ControllerConfig(limits=ControlLimitsConfig(control_min=0.5), safe_control=0.0),
     'safe_control', 'must lie within'),
    (lambda: ExcitationConfig(excitation_window=0.0), 'excitation_window', 'must be > 0'),
    (lambda: ExcitationConfig(excitation_threshold=-1.0), 'excitation_threshold',
     'must be >= 0'),
])
def test_invalid_limits_and_excitation_settings_are_refused(make, name, rule):
    with pytest.raises(ParameterError) as caught:
        make()
    assert caught.value.name == name and rule in caught.value.rule


@pytest.mark.parametrize('p', [1, 3, 4])
def test_excitation_of_a_longer_regressor_is_the_smallest_eigenvalue_of_the_window(p):
    rng = np.random.default_rng(p)
    ticks = 50
    ring, window = excitation_buffers(ticks, p)
    assert ring.shape == (ticks, p * (p + 1) // 2 + 1)
    samples, steps = [], []
    for k in range(3 * ticks + 7):  # wraps three times, then part of a window
        phi, dt = rng.normal(size=p) + np.arange(p), float(rng.uniform(0.001, 0.002))
        samples.append(phi)
        steps.append(dt)
        level = excitation_update(ring, window, phi, dt)
        # the window's last ticks, straight from the samples
        last = slice(max(0, k + 1 - ticks), k + 1)
        gram = sum(np.outer(x, x) * h for x, h in zip(samples[last], steps[last]))
        expected = np.linalg.eigvalsh(gram / sum(steps[last]))[0]
        assert level == pytest.approx(max(expected, 0.0), rel=1e-9, abs=1e-12), k


def test_excitation_of_a_rank_deficient_longer_regressor_is_zero():
    ring, window = excitation_buffers(40, 3)
    for k in range(100):  # phi_2 = phi_0 + phi_1: never excites the direction [1, 1, -1]
        a, b = math.sin(0.3 * k), math.cos(0.17 * k)
        level = excitation_update(ring, window, np.array([a, b, a + b]), 0.01)
    assert level == pytest.approx(0.0, abs=1e-12)


def test_adapt_false_keeps_the_gains_at_every_tick():
    config = ControllerConfig(law=AdaptiveLawConfig(initial_gain_y=0.4, initial_gain_r=0.9,
                                                    adapt=False))
    fixed = AdaptiveController(config, period=0.01)
    for k in range(50):
        y = 0.1 * k
        u, _, _, adaptation = fixed.update(y, 1.0, 0.0, 0.01, True)
        assert adaptation == FROZEN
        assert u == 0.4 * y + 0.9 * 1.0  # fixed-gain control, u = k_y*y + k_r*r
    assert fixed.gains == (0.4, 0.9)


@pytest.mark.parametrize('freeze', [False, True], ids=['no freeze', 'freeze'])
def test_a_window_nobody_reads_is_not_measured_and_changes_no_control(freeze):
    # The offline loop reports no excitation (ExcitationConfig.settings(monitor=False)): the
    # window is measured only for the freeze, and every control and gain stays the same.
    config = ExcitationConfig(excitation_window=0.05, excitation_threshold=0.2,
                              freeze_on_low_excitation=freeze)
    law, limits = AdaptiveLawConfig().settings(), ControlLimitsConfig().limits()
    # a constant regressor (excitation 0), then one that alternates (excitation about 1)
    regressors = [(0.8, 1.0)] * 20 + [((-1.0) ** k, 1.0) for k in range(20)]
    runs = {}
    for monitor in (True, False):
        state = np.array([0.5, 0.5, 0.0])
        ring, window = config.buffers(0.01, monitor)
        ticks = [controller_tick(law, limits, config.settings(monitor), state, ring, window,
                                 phi, 0.1, 0.01, True) for phi in regressors]
        runs[monitor] = ticks, state, ring
    (on, state_on, _), (off, state_off, ring_off) = runs[True], runs[False]
    assert [tick[:3] for tick in off] == [tick[:3] for tick in on]  # u, saturation, gains
    assert np.array_equal(state_off, state_on)
    adaptations = [tick[2] for tick in on]
    if freeze:
        assert [tick[3] for tick in off] == [tick[3] for tick in on]
        assert adaptations[:20] == [FROZEN] * 20 and ADAPTED in adaptations[20:]
    else:
        assert all(math.isnan(tick[3]) for tick in off)
        assert not any(math.isnan(tick[3]) for tick in on)
        assert adaptations == [ADAPTED] * 40
        assert ring_off.shape[0] == 1 and not ring_off.any()  # one row, never written
