"""The reference model: exact discretization, its stability rule and the rules of its forms."""

import math

from direct_str_ros.core.reference_model import (
    initial_state, model_steps, ReferenceModel, ReferenceModelConfig)
from direct_str_ros.core.validation import ParameterError
import pytest


def test_constant_command_follows_the_analytic_step_response():
    model = ReferenceModel(ReferenceModelConfig(a_m=-1.5, b_m=1.5, initial_output=0.0))
    for _ in range(1000):
        y_m = model.advance(2.0, 0.002)
    assert y_m == pytest.approx(2.0 * (1.0 - math.exp(-1.5 * 2.0)), rel=1e-12)


def test_unit_dc_gain_when_b_m_equals_minus_a_m():
    model = ReferenceModel(ReferenceModelConfig())
    for _ in range(200):
        model.advance(1.0, 0.5)
    assert model.output == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize('a_m', [0.0, 0.5, math.nan])
def test_unstable_or_invalid_model_is_refused(a_m):
    with pytest.raises(ParameterError) as caught:
        ReferenceModelConfig(a_m=a_m)
    assert caught.value.name == 'a_m'


def test_rule_is_stated():
    with pytest.raises(ParameterError, match=r"'a_m' = 0\.5 is invalid: must be < 0"):
        ReferenceModelConfig(a_m=0.5)


@pytest.mark.parametrize('order', [0, -1, 1.5, True, 21, 'two'])
def test_order_is_a_whole_number_from_1_to_20(order):
    with pytest.raises(ParameterError) as caught:
        ReferenceModelConfig(order=order)
    assert caught.value.name == 'order'
    assert 'must be a whole number, 1 <= order <= 20' in caught.value.rule


def test_a_higher_order_needs_the_transfer_function_form():
    with pytest.raises(ParameterError) as caught:
        ReferenceModelConfig(order=2)
    assert caught.value.name == 'order'
    assert 'needs the transfer-function form' in caught.value.rule


@pytest.mark.parametrize('numerator, denominator, name, rule', [
    ((4.0,), (2.8, 4.0), 'numerator', 'must have order = 2 coefficients'),
    ((0.0, 4.0), (2.8,), 'denominator', 'must have order = 2 coefficients'),
    ((0.0, 4.0), (2.8, 4.0, 1.0), 'denominator', 'must have order = 2 coefficients'),
    ((0.0, 0.0), (2.8, 4.0), 'numerator', 'must not be all zero'),
    ((math.nan, 4.0), (2.8, 4.0), 'numerator', 'every entry must be finite'),
    ((0.0, 4.0), (2.8, math.inf), 'denominator', 'every entry must be finite'),
    ((0.0, 4.0), (-2.8, 4.0), 'denominator', 'must be stable'),
])
def test_transfer_function_rules_name_the_array(numerator, denominator, name, rule):
    with pytest.raises(ParameterError) as caught:
        ReferenceModelConfig(order=2, numerator=numerator, denominator=denominator)
    assert caught.value.name == name
    assert rule in caught.value.rule


def test_first_order_transfer_function_form_is_the_shorthand():
    config = ReferenceModelConfig(numerator=(2.0,), denominator=(3.0,))
    assert config.transfer_function_given
    assert config.first_order() == (-3.0, 2.0)
    assert config.transfer_function() == ReferenceModelConfig(
        a_m=-3.0, b_m=2.0).transfer_function()
    with pytest.raises(ParameterError, match='must be stable: poles 3'):
        ReferenceModelConfig(numerator=(2.0,), denominator=(-3.0,))
    default = ReferenceModelConfig()
    assert not default.transfer_function_given
    assert default.first_order() == (-1.5, 1.5)
    assert default.transfer_function().numerator == (1.5,)
    assert default.transfer_function().denominator == (1.5,)


def test_b_m_zero_is_refused_as_a_zero_numerator_is():
    with pytest.raises(ParameterError, match="'b_m' = 0.0 is invalid: must be nonzero"):
        ReferenceModelConfig(b_m=0.0)


def test_higher_order_has_no_first_order_coefficients():
    config = ReferenceModelConfig(order=2, numerator=(0.0, 4.0), denominator=(2.8, 4.0))
    assert config.numerator == (0.0, 4.0) and config.denominator == (2.8, 4.0)
    with pytest.raises(ValueError, match='order 2 has no first-order coefficients'):
        config.first_order()


def test_state_starts_at_the_initial_output_and_is_kept_by_a_reconfiguration():
    config = ReferenceModelConfig(order=3, numerator=(0.0, 0.0, 6.0),
                                  denominator=(6.0, 11.0, 6.0), initial_output=0.7)
    assert initial_state(config).tolist() == [0.7, 0.0, 0.0]
    assert initial_state(ReferenceModelConfig(initial_output=0.2)).tolist() == [0.2]
    assert model_steps(config).order == 3
    model = ReferenceModel(config)
    for _ in range(10):
        model.advance(1.0, 0.01)
    state = model.state
    model.reconfigure(ReferenceModelConfig(order=3, numerator=(0.0, 0.0, 8.0),
                                           denominator=(6.0, 11.0, 6.0)))
    assert model.state.tolist() == state.tolist()
    assert model.output == state[0]
    with pytest.raises(ValueError, match='order cannot change'):
        model.reconfigure(ReferenceModelConfig())
    with pytest.raises(ValueError, match='must be >= 0'):
        model.advance(1.0, -0.01)
    model.reset()  # to the initial output in force: the new configuration's
    assert model.state.tolist() == [0.0, 0.0, 0.0]
