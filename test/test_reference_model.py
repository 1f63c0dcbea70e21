"""The reference model: exact discretization and its stability rule."""

import math

from direct_str_ros.core.reference_model import ReferenceModel, ReferenceModelConfig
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
