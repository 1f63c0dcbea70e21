"""The simulated plant: exactness, the coefficient schedule, and its validation rules."""

import math
import subprocess
import sys

from direct_str_ros.core.plant import (
    _splitmix64, advance_with_actuator, dropout_draw, MAX_NOISE_SEED, measurement_noise, Plant,
    plant_memo, PlantConfig, zoh_matrices)
from direct_str_ros.core.validation import ParameterError
import numpy as np
import pytest


def analytic(a, b, y0, u, t):
    """Solution of dy/dt = a*y + b*u with constant u."""
    return -b * u / a + (y0 + b * u / a) * math.exp(a * t)


def test_defaults_are_the_lessons_plant():
    config = PlantConfig()
    assert config.coefficients_at(0.0) == (-0.6, 1.2)
    assert config.coefficients_at(19.999) == (-0.6, 1.2)
    assert config.coefficients_at(20.0) == (-1.0, 0.8)
    assert config.coefficients_at(1e6) == (-1.0, 0.8)


def test_sampled_plant_with_held_input_is_exact():
    plant = Plant(PlantConfig(initial_output=0.3, schedule_times=[0.0],
                              schedule_a=[-0.6], schedule_b=[1.2]))
    h = 0.002
    for k in range(1, 2501):
        y = plant.advance(0.8, (k - 1) * h, k * h)
    assert y == pytest.approx(analytic(-0.6, 1.2, 0.3, 0.8, 5.0), rel=1e-12)


def test_change_inside_a_step_is_split_exactly():
    config = PlantConfig(initial_output=1.0, schedule_times=[0.0, 0.25],
                         schedule_a=[-0.6, -1.0], schedule_b=[1.2, 0.8])
    plant = Plant(config)
    y = plant.advance(0.5, 0.0, 1.0)
    expected = analytic(-1.0, 0.8, analytic(-0.6, 1.2, 1.0, 0.5, 0.25), 0.5, 0.75)
    assert y == pytest.approx(expected, rel=1e-13)


def test_output_is_the_only_state_and_reset_restores_it():
    plant = Plant(PlantConfig(initial_output=0.25))
    plant.advance(1.0, 0.0, 0.5)
    assert plant.output != 0.25
    plant.reset()
    assert plant.output == 0.25


def test_interval_ending_before_it_starts_is_refused():
    with pytest.raises(ValueError, match='before its start'):
        Plant(PlantConfig()).advance(0.0, 1.0, 0.5)


@pytest.mark.parametrize('kwargs, name, rule', [
    ({'schedule_b': [1.2, 0.0]}, 'schedule_b', 'nonzero'),
    ({'schedule_a': [-0.6]}, 'schedule_a', 'as many entries'),
    ({'schedule_b': [1.2, 0.8, 1.0]}, 'schedule_b', 'as many entries'),
    ({'schedule_times': [0.0, 20.0, 10.0], 'schedule_a': [1.0, 1.0, 1.0],
      'schedule_b': [1.0, 1.0, 1.0]}, 'schedule_times', 'strictly increasing'),
    ({'schedule_times': [0.0, 0.0]}, 'schedule_times', 'strictly increasing'),
    ({'schedule_times': [1.0, 20.0]}, 'schedule_times', 'first entry must be 0.0'),
    ({'schedule_times': [], 'schedule_a': [], 'schedule_b': []}, 'schedule_times',
     'at least one'),
    ({'schedule_a': [-0.6, math.nan]}, 'schedule_a', 'finite'),
    ({'initial_output': math.inf}, 'initial_output', 'finite'),
    ({'output_disturbance_frequency': 1.7e308}, 'output_disturbance_frequency', '<= 1e+12'),
])
def test_invalid_configuration_names_parameter_and_rule(kwargs, name, rule):
    with pytest.raises(ParameterError) as caught:
        PlantConfig(**kwargs)
    assert caught.value.name == name
    assert rule in str(caught.value)
    assert f"'{name}'" in str(caught.value)


def rk4_plant_with_actuator(a, b, wn, zeta, u, seconds, h=1e-5):
    def f(x):
        y, p, v = x
        return np.array([a * y + b * p, v, wn * wn * (u - p) - 2 * zeta * wn * v])
    x = np.zeros(3)
    for _ in range(round(seconds / h)):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize('wn, zeta', [(15.1327, 0.99124), (5.0, 0.2), (30.0, 2.0)])
def test_actuator_dynamics_are_discretized_exactly(wn, zeta):
    # Rohrs' actuator 229/(s^2 + 30 s + 229) and two others, against a fine RK4
    state, memo = np.zeros(3), plant_memo()
    for k in range(50):  # 50 steps of 10 ms, then compare at 0.5 s
        advance_with_actuator(memo, (0.0,), (-1.0,), (2.0,), wn, zeta, state, 1.0, k * 0.01,
                              (k + 1) * 0.01)
    np.testing.assert_allclose(state, rk4_plant_with_actuator(-1.0, 2.0, wn, zeta, 1.0, 0.5),
                               rtol=1e-9, atol=1e-12)
    step = zoh_matrices(-1.0, 2.0, wn, zeta, 0.0)
    np.testing.assert_array_equal(step[:, :3], np.eye(3))  # a step of zero is no step


def test_actuator_has_unit_dc_gain_so_the_plant_settles_where_it_would_without():
    plant = Plant(PlantConfig(schedule_times=[0.0], schedule_a=[-1.0],
                              schedule_b=[2.0], actuator_natural_frequency=10.0))
    plant.advance(1.0, 0.0, 30.0)
    assert plant.output == pytest.approx(2.0, rel=1e-9)  # -b/a * u


def test_measurement_disturbance_and_noise_are_added_to_the_published_output_only():
    config = PlantConfig(output_disturbance_amplitude=0.5, output_disturbance_frequency=2.0,
                         output_noise_stddev=0.1, noise_seed=7)
    plant = Plant(config)
    plant.advance(1.0, 0.0, 0.1)
    true = plant.output
    assert plant.measured(0.1, 3) == true + 0.5 * math.sin(0.2) + 0.1 * measurement_noise(7, 3)
    assert plant.output == true  # the state is not disturbed


def test_noise_is_a_reproducible_standard_normal_sequence():
    samples = np.array([measurement_noise(42, k) for k in range(20000)])
    # the same in a fresh interpreter (no state carried between draws or processes)
    fresh = subprocess.run(
        [sys.executable, '-c', 'from direct_str_ros.core.plant import measurement_noise; '
         'print([measurement_noise(42, k) for k in (0, 1, 7777)])'],
        capture_output=True, text=True, check=True, timeout=60).stdout
    assert fresh.strip() == repr([float(samples[k]) for k in (0, 1, 7777)])
    assert abs(samples.mean()) < 0.03 and abs(samples.std() - 1.0) < 0.02
    assert measurement_noise(43, 0) != measurement_noise(42, 0)


def test_the_counter_mix_is_splitmix64():
    # Vigna's splitmix64 from the state 1234567: its published first three outputs
    state, outputs = 1234567, []
    for _ in range(3):
        outputs.append(_splitmix64(state))
        state = (state + 0x9E3779B97F4A7C15) % 2 ** 64
    assert outputs == [6457827717110365317, 3203168211198807973, 9817491932198370423]


def test_every_accepted_seed_has_its_own_stream_and_a_larger_one_is_refused():
    # seeds 2^31 apart shared their streams before the bound (the seed fills 31 bits)
    assert PlantConfig(noise_seed=MAX_NOISE_SEED).noise_seed == 2 ** 31 - 1
    first = [measurement_noise(0, k) for k in range(8)]
    assert [measurement_noise(MAX_NOISE_SEED, k) for k in range(8)] != first
    assert [dropout_draw(MAX_NOISE_SEED, k) for k in range(8)] != \
        [dropout_draw(0, k) for k in range(8)]
    with pytest.raises(ParameterError, match=r"'noise_seed' = 2147483648 .*<= 2147483647"):
        PlantConfig(noise_seed=2 ** 31)


def test_input_disturbance_is_added_to_the_control():
    with_offset = Plant(PlantConfig(input_disturbance=0.25))
    plain = Plant(PlantConfig())
    assert with_offset.advance(1.0, 0.0, 0.5) == plain.advance(1.25, 0.0, 0.5)


def test_the_plants_memo_of_actuator_steps_changes_no_bit():
    config = PlantConfig(schedule_times=[0.0, 0.0105], schedule_a=[-1.0, -2.0],
                         schedule_b=[2.0, 1.0], actuator_natural_frequency=15.0,
                         input_disturbance=0.1)
    plant, state = Plant(config), np.zeros(3)
    for k in range(20):  # the schedule changes inside the sixth step
        t0, t1 = k * 0.002, (k + 1) * 0.002
        u = math.sin(k)
        # a fresh memo: each step computed anew
        expected = advance_with_actuator(plant_memo(), config.schedule_times,
                                         config.schedule_a, config.schedule_b, 15.0, 1.0,
                                         state, u + 0.1, t0, t1)
        assert plant.advance(u, t0, t1) == expected, k


def test_the_channel_delays_by_whole_ticks_and_loses_samples_reproducibly():
    delayed = Plant(PlantConfig(measurement_delay=3))
    published = [delayed.channel(float(k), k) for k in range(1, 9)]
    assert published == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
    lossy = Plant(PlantConfig(measurement_dropout=0.3, noise_seed=5))
    published = [lossy.channel(1.0, k) for k in range(1, 10001)]
    lost = sum(math.isnan(value) for value in published)
    assert 2800 < lost < 3200
    again = Plant(PlantConfig(measurement_dropout=0.3, noise_seed=5))
    assert [math.isnan(again.channel(1.0, k)) for k in range(1, 10001)] == \
        [math.isnan(value) for value in published]


@pytest.mark.parametrize('kwargs, name', [
    ({'measurement_delay': -1}, 'measurement_delay'),
    ({'measurement_delay': 2.5}, 'measurement_delay'),
    ({'measurement_dropout': 1.0}, 'measurement_dropout'),
    ({'measurement_dropout': -0.1}, 'measurement_dropout'),
])
def test_invalid_channel_settings_are_refused(kwargs, name):
    with pytest.raises(ParameterError) as caught:
        PlantConfig(**kwargs)
    assert caught.value.name == name
