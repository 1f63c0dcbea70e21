"""The self-tuner's tick: limits with anti-windup, discarded updates, frozen estimation."""

import math

from direct_str_ros.core.control_limits import ControlLimitsConfig
from direct_str_ros.core.direct_str import DirectStrConfig, str_applied, str_state, str_step
from direct_str_ros.core.self_tuning_controller import (
    ADAPTED, DISCARDED, FROZEN, SelfTuningController)
from helpers import refill_oracle
import numpy as np
import pytest
import scipy.signal

EXAMPLE = {'str_order': 2, 'str_delay': 1, 'model_denominator_q': (-1.3205, 0.4966)}


def controller(safe=0.0, **limits):
    return SelfTuningController(DirectStrConfig(**EXAMPLE),
                                ControlLimitsConfig(**limits).limits(), safe)


def test_without_limits_the_tick_is_the_self_tuners_step_and_feeds_back_its_control():
    tick = controller()
    settings, state = DirectStrConfig(**EXAMPLE).settings(), str_state(DirectStrConfig(**EXAMPLE))
    for k, (y, u_c) in enumerate([(0.0, 1.0), (0.1, 1.0), (0.3, 1.0), (0.2, -1.0)]):
        v, error = str_step(settings, state, y, u_c, True)
        str_applied(settings, state, v)
        result = tick.update(y, u_c, 0.5, True)
        assert result.control == v and result.prediction_error == error, k
        assert result.adaptation == ADAPTED
    assert np.array_equal(tick.parameters, state.theta)
    assert np.array_equal(tick.covariance, state.covariance)


def test_a_limited_control_is_what_the_self_tuner_remembers():
    limited = controller(control_min=-0.1, control_max=0.1)
    result = limited.update(0.0, 1.0, 0.5, True)  # v = t0 u_c / r0 = 0.1761
    assert result.control == 0.1 and result.saturation != 0
    # its next step computes v with the applied u(t-1) = 0.2, the RST anti-windup form
    config = DirectStrConfig(**EXAMPLE)
    settings, state = config.settings(), str_state(config)
    str_step(settings, state, 0.0, 1.0, True)
    str_applied(settings, state, 0.1)
    v, _ = str_step(settings, state, 0.05, 1.0, True)
    assert limited.update(0.05, 1.0, 0.5, True).control == min(max(v, -0.1), 0.1)


def test_an_update_that_would_overflow_is_discarded_and_the_estimate_kept():
    tick = controller()
    tick.update(0.1, 1.0, 0.5, True)
    discarded = 0
    for y in (1e300, 1e300, -1e300, 1e300):
        before, covariance = tick.parameters, tick.covariance
        result = tick.update(y, 1.0, 0.5, True)
        if result.adaptation == DISCARDED:
            discarded += 1
            assert np.array_equal(tick.parameters, before)
            assert np.array_equal(tick.covariance, covariance)
        assert np.all(np.isfinite(tick.parameters)) and np.all(np.isfinite(tick.covariance))
    assert discarded > 0


def test_frozen_estimation_keeps_the_estimate_and_the_covariance():
    tick = controller()
    start = tick.parameters, tick.covariance
    for y in (0.1, 0.2, 0.4):
        assert tick.update(y, 1.0, 0.5, False).adaptation == FROZEN
    assert np.array_equal(tick.parameters, start[0])
    assert np.array_equal(tick.covariance, start[1])


def test_the_rate_limit_starts_from_the_safe_control():
    tick = controller(safe=0.5, control_rate_limit=0.2)
    # v = t0 u_c / r0 = 1.761 with u_c = 10: the first step may rise by 0.2 * 0.5 only
    assert tick.update(0.0, 10.0, 0.5, True).control == pytest.approx(0.6)


def test_reset_and_restore():
    tick = controller()
    tick.update(0.2, 1.0, 0.5, True)
    tick.reset()
    config = DirectStrConfig(**EXAMPLE)
    assert np.array_equal(tick.parameters, config.initial_parameters)
    tick.restore([2.0, 0.1, 0.3, -0.2], np.eye(4))
    assert np.array_equal(tick.parameters, [2.0, 0.1, 0.3, -0.2])
    with pytest.raises(ValueError, match='does not fit'):
        tick.restore([1.0, 0.0], np.eye(2))
    with pytest.raises(ValueError, match='not finite'):
        tick.restore([math.nan, 0.0, 0.0, 0.0], np.eye(4))
    with pytest.raises(ValueError, match='cannot change'):
        tick.reconfigure(DirectStrConfig(str_order=1, model_denominator_q=(-0.5,),
                                         initial_parameters=(1.0, 0.0)),
                         ControlLimitsConfig().limits())


@pytest.mark.parametrize('structure, held', [
    (EXAMPLE, 1),  # n = 2, d0 = 1: max(n, d0) - 1 = 1
    ({'str_order': 1, 'str_delay': 2, 'model_denominator_q': (-0.5,), 'observer_q': (0.2,),
      'initial_parameters': (1.0, 0.0)}, 1),
])
def test_after_a_hold_or_a_restore_the_signals_are_refilled_before_estimating(
        structure, held):
    refill = refill_oracle(DirectStrConfig(**structure))
    assert refill > 20  # the filter's memory, not only the regressor's length (2 and 3 were)
    for start in ('hold', 'restore'):
        tick = SelfTuningController(DirectStrConfig(**structure),
                                    ControlLimitsConfig().limits(), 0.25)
        for y in (0.1, 0.3, 0.2):
            tick.update(y, 1.0, 0.5, True)
        if start == 'hold':
            tick.hold(0.25)
        else:
            tick.restore(tick.parameters, tick.covariance)
        theta, last = tick.parameters, tick.last_control  # (0.25 after the hold)
        for k in range(refill):
            result = tick.update(0.5 + 0.1 * k, -1.0, 0.5, True)
            assert result.adaptation == FROZEN and math.isnan(result.prediction_error)
            assert np.array_equal(tick.parameters, theta)
            if k < held:
                assert result.control == last, (start, k)  # the control held meanwhile
        result = tick.update(0.9, -1.0, 0.5, True)
        assert result.adaptation == ADAPTED and not np.array_equal(tick.parameters, theta)


def test_a_hold_before_the_first_step_keeps_the_start_at_rest():
    # waiting at the start: the offline loop's start, bit for bit
    held, plain = controller(), controller()
    held.hold(0.0)
    for y in (0.1, 0.3, 0.2):
        assert held.update(y, 1.0, 0.5, True) == plain.update(y, 1.0, 0.5, True)


def example_3_7_plant():
    """Return Example 3.7's plant: ``A``, ``B`` and the true ``[r0, r1, s0, s1]`` (A_o = 1)."""
    a = np.array([1.0, -1.6065, 0.6065])
    b = np.array([0.1065, 0.0902])
    a_m = np.array([1.0, -1.3205, 0.4966])
    return a, b, np.array([b[0], b[1], a_m[1] - a[1], a_m[2] - a[2]])


@pytest.mark.parametrize('interruption', ['hold', 'lost'])
def test_after_a_hold_the_first_estimation_step_regresses_on_a_consistent_history(
        interruption):
    # Started at the true R and S, the self-tuner's prediction error is rounding; one tick
    # without a sample restarted the filters, and with a re-fill as long as the regressor
    # alone the first step after it saw -0.44 and moved the estimate by a tenth. A lost
    # sample (the law interface's tick without a new sample) only held the control: the
    # history went on one sample short, the estimate 13% off at 5% of samples lost.
    from direct_str_ros.core.controller import ControllerConfig
    from direct_str_ros.core.self_tuning_controller import SelfTunerConfig, SelfTunerLaw
    a, b, truth = example_3_7_plant()
    a_m = (1.0, *EXAMPLE['model_denominator_q'])
    config = DirectStrConfig(**EXAMPLE, initial_parameters=tuple(truth))
    law = SelfTunerLaw(SelfTunerConfig(ControllerConfig(), config), 0.5)
    command = np.sign(np.sin(2 * np.pi * np.arange(400) / 50))
    y, u, errors = np.zeros(400), np.zeros(400), {}
    for t in range(2, 400):
        y[t] = -a[1] * y[t - 1] - a[2] * y[t - 2] + b[0] * u[t - 1] + b[1] * u[t - 2]
        if t == 150:  # no sample at this tick: the control held
            if interruption == 'hold':  # an input stale: safe control (here the last one)
                law.hold(u[t - 1])
                u[t] = u[t - 1]
            else:  # the RST law on the last good y in the lost one's place
                u[t] = law.tick(math.nan, command[t], 0.0, 0.5, False, False).control
                r0, r1, s0, s1 = truth
                assert u[t] == pytest.approx((sum(a_m) * command[t] - s0 * y[t - 1] -
                                              s1 * y[t - 1] - r1 * u[t - 1]) / r0, rel=1e-12)
            assert law.tuner.refilling == refill_oracle(config)
            continue
        tick = law.tick(y[t], command[t], 0.0, 0.5, True, True)
        u[t], errors[t] = tick.control, tick.prediction_error
    first = 151 + refill_oracle(config)  # the first step after the re-fill
    assert all(math.isnan(errors[t]) for t in range(151, first))
    assert all(abs(errors[t]) < 1e-6 for t in range(first, 400)) and errors[first] != 0.0
    assert np.max(np.abs(law.tuner.parameters - truth)) < 1e-6


def test_with_lost_samples_the_estimate_still_finds_the_plant():
    # Example 3.7's loop with 5% of its samples lost (seeded): each lost tick only held the
    # control and the history went on one sample short, so the estimate ended 4% off the
    # true R and S after 3000 ticks; it now goes on with the held sample, estimates only on
    # a consistent history and ends at the truth.
    from direct_str_ros.core.controller import ControllerConfig
    from direct_str_ros.core.self_tuning_controller import SelfTunerConfig, SelfTunerLaw
    a, b, truth = example_3_7_plant()
    law = SelfTunerLaw(SelfTunerConfig(ControllerConfig(), DirectStrConfig(**EXAMPLE)), 0.5)
    lost = np.random.default_rng(3).random(3000) < 0.05
    command = np.sign(np.sin(2 * np.pi * np.arange(3000) / 50))
    y, u, a_m = np.zeros(3000), np.zeros(3000), (1.0, *EXAMPLE['model_denominator_q'])
    desired = scipy.signal.lfilter([0.0, sum(a_m)], a_m, command)  # q^-1 A_m(1) / A_m
    for t in range(2, 3000):
        y[t] = -a[1] * y[t - 1] - a[2] * y[t - 2] + b[0] * u[t - 1] + b[1] * u[t - 2]
        good = not (t > 10 and lost[t])
        u[t] = law.tick(y[t] if good else math.nan, command[t], 0.0, 0.5, good, good).control
    assert lost.sum() > 100
    assert np.max(np.abs(law.tuner.parameters - truth)) < 1e-3
    assert np.sqrt(np.mean((y - desired)[-1000:] ** 2)) < 0.05  # 0.066 before


def test_a_sample_lost_while_a_refill_still_holds_its_control_holds_it_too():
    # n = 3: the first max(n, d0) - 1 = 2 ticks of a re-fill keep the held control (the RST
    # law's history is zeros); a sample lost then ran the law on those zeros
    structure = {'str_order': 3, 'str_delay': 1, 'model_denominator_q': (-0.5, 0.0, 0.0),
                 'initial_parameters': (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)}
    tuner = SelfTuningController(DirectStrConfig(**structure), ControlLimitsConfig().limits(),
                                 0.25)
    for y in (0.1, 0.3, 0.2):
        tuner.update(y, 1.0, 0.5, True)
    tuner.hold(0.25)  # safe control: restart
    assert tuner.update(0.5, 1.0, 0.5, True).control == 0.25  # the first held tick
    assert tuner.lost(1.0, 0.5).control == 0.25  # lost: still held (was the law on zeros)
    assert tuner.update(0.6, 1.0, 0.5, True).control != 0.25  # two samples in: the law
