"""The simulated plant: exactness, the coefficient schedule, and its validation rules."""

import math

from direct_str_ros.core.plant import FirstOrderPlant, PlantConfig
from direct_str_ros.core.validation import ParameterError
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
    plant = FirstOrderPlant(PlantConfig(initial_output=0.3, schedule_times=[0.0],
                                        schedule_a=[-0.6], schedule_b=[1.2]))
    h = 0.002
    for k in range(1, 2501):
        y = plant.advance(0.8, (k - 1) * h, k * h)
    assert y == pytest.approx(analytic(-0.6, 1.2, 0.3, 0.8, 5.0), rel=1e-12)


def test_change_inside_a_step_is_split_exactly():
    config = PlantConfig(initial_output=1.0, schedule_times=[0.0, 0.25],
                         schedule_a=[-0.6, -1.0], schedule_b=[1.2, 0.8])
    plant = FirstOrderPlant(config)
    y = plant.advance(0.5, 0.0, 1.0)
    expected = analytic(-1.0, 0.8, analytic(-0.6, 1.2, 1.0, 0.5, 0.25), 0.5, 0.75)
    assert y == pytest.approx(expected, rel=1e-13)


def test_output_is_the_only_state_and_reset_restores_it():
    plant = FirstOrderPlant(PlantConfig(initial_output=0.25))
    plant.advance(1.0, 0.0, 0.5)
    assert plant.output != 0.25
    plant.reset()
    assert plant.output == 0.25


def test_interval_ending_before_it_starts_is_refused():
    with pytest.raises(ValueError, match='before its start'):
        FirstOrderPlant(PlantConfig()).advance(0.0, 1.0, 0.5)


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
])
def test_invalid_configuration_names_parameter_and_rule(kwargs, name, rule):
    with pytest.raises(ParameterError) as caught:
        PlantConfig(**kwargs)
    assert caught.value.name == name
    assert rule in str(caught.value)
    assert f"'{name}'" in str(caught.value)
