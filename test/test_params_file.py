"""The ROS 2 parameter-file reader, and the shipped configuration of the lesson."""

from pathlib import Path

from direct_str_ros.adaptive_law import AdaptiveLawConfig
from direct_str_ros.params_file import (
    load_parameters, parameters_for, ParametersFileError, parse_parameters)
from direct_str_ros.plant import PlantConfig
from direct_str_ros.reference_model import ReferenceModelConfig
from direct_str_ros.reference_signal import ReferenceSignalConfig
import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'lesson_study.yaml'


def test_sections_wildcard_namespaces_and_groups():
    table = parse_parameters(
        '/**:\n  ros__parameters:\n    rate_hz: 250.0\n'
        '/robot/plant:\n  ros__parameters:\n    rate_hz: 100.0\n    group:\n      x: 1\n'
        'controller:\n  ros__parameters:\n    gamma_y: 2.0\n')
    assert parameters_for(table, 'plant') == {'rate_hz': 100.0, 'group.x': 1}
    assert parameters_for(table, 'controller') == {'rate_hz': 250.0, 'gamma_y': 2.0}
    assert parameters_for(table, 'reference_model') == {'rate_hz': 250.0}


@pytest.mark.parametrize('text, message', [
    ('plant: [1, 2', 'not valid YAML'),
    ('- 1\n- 2\n', 'top level'),
    ('plant:\n  rate_hz: 1.0\n', "'ros__parameters'"),
    ('plant:\n  ros__parameters: 3\n', "'ros__parameters'"),
    ('plant:\n  ros__parameters: {}\n  extra: 1\n', 'other than'),
])
def test_malformed_files_are_refused_with_the_reason(text, message):
    with pytest.raises(ParametersFileError, match=message):
        parse_parameters(text, 'f.yaml')


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(ParametersFileError, match='cannot read'):
        load_parameters(tmp_path / 'absent.yaml')


def test_shipped_config_is_the_lessons_study_at_500_hz():
    table = load_parameters(CONFIG)
    for node in ('plant', 'controller', 'reference_model', 'reference_generator',
                 'lockstep_clock'):
        assert parameters_for(table, node)['rate_hz'] == 500.0
    plant = parameters_for(table, 'plant')
    assert PlantConfig(**{k: plant[k] for k in (
        'initial_output', 'schedule_times', 'schedule_a', 'schedule_b')}) == PlantConfig()
    model = parameters_for(table, 'reference_model')
    assert ReferenceModelConfig(model['a_m'], model['b_m'], model['initial_output']) == \
        ReferenceModelConfig()
    reference = parameters_for(table, 'reference_generator')
    del reference['rate_hz']
    assert ReferenceSignalConfig(**reference) == ReferenceSignalConfig()
    controller = parameters_for(table, 'controller')
    assert AdaptiveLawConfig(**{k: controller[k] for k in (
        'gamma_y', 'gamma_r', 'sign_b', 'initial_gain_y', 'initial_gain_r')}) == \
        AdaptiveLawConfig()
    assert parameters_for(table, 'lockstep_clock')['duration'] == 40.0
