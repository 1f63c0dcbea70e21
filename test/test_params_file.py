"""Parameter files: refused at the boundary with the reason, read by rcl as ros2 run reads them."""

from pathlib import Path

from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.reference_model import ReferenceModelConfig
from direct_str_ros.core.reference_signal import ReferenceSignalConfig
from direct_str_ros.tools.params_file import (
    check_parameter_file, node_parameters, ParametersFileError)
import pytest

CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'lesson_study.yaml'


def write(tmp_path, text, name='p.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_sections_wildcard_namespaces_and_groups_match_as_for_ros2_run(tmp_path):
    path = write(tmp_path,
                 '/**:\n  ros__parameters:\n    rate_hz: 250.0\n'
                 '/robot/plant:\n  ros__parameters:\n    rate_hz: 100.0\n    group:\n      x: 1\n'
                 'controller:\n  ros__parameters:\n    gamma_y: 2.0\n'
                 '/**/reference_model:\n  ros__parameters:\n    a_m: -3.0\n')
    assert check_parameter_file(path)['/robot/plant'] == {'rate_hz': 100.0, 'group.x': 1}
    root = node_parameters(path, ['plant', 'controller', 'reference_model'])
    assert root['plant'] == {'rate_hz': 250.0}  # /robot/plant is not /plant
    assert root['controller'] == {'rate_hz': 250.0, 'gamma_y': 2.0}
    assert root['reference_model'] == {'rate_hz': 250.0, 'a_m': -3.0}
    robot = node_parameters(path, ['plant', 'controller', 'reference_model'], '/robot')
    assert robot['plant'] == {'rate_hz': 100.0, 'group.x': 1}
    assert robot['controller'] == {'rate_hz': 250.0}  # 'controller' is /controller
    assert robot['reference_model'] == {'rate_hz': 250.0, 'a_m': -3.0}


@pytest.mark.parametrize('text, message', [
    ('plant: [1, 2', 'not valid YAML'),
    ('- 1\n- 2\n', 'top level'),
    ('plant:\n  rate_hz: 1.0\n', "'ros__parameters'"),
    ('plant:\n  ros__parameters: 3\n', "'ros__parameters'"),
    ('plant:\n  ros__parameters: {}\n  extra: 1\n', 'other than'),
    ('plant:\n  ros__parameters:\n    a: 1\n    a: 2\n', "duplicate key 'a'"),
    ('plant:\n  ros__parameters: {}\nplant:\n  ros__parameters: {}\n', "duplicate key 'plant'"),
])
def test_malformed_files_are_refused_with_the_reason(tmp_path, text, message):
    with pytest.raises(ParametersFileError, match=message):
        check_parameter_file(write(tmp_path, text))


def test_missing_and_undecodable_files_are_refused(tmp_path):
    with pytest.raises(ParametersFileError, match='cannot read'):
        check_parameter_file(tmp_path / 'absent.yaml')
    binary = tmp_path / 'binary.yaml'
    binary.write_bytes(b'plant:\n  ros__parameters:\n    x: "\xff\xfe"\n')
    with pytest.raises(ParametersFileError, match='not UTF-8'):
        check_parameter_file(binary)
    with pytest.raises(ParametersFileError, match='cannot read'):
        check_parameter_file(tmp_path)  # a directory


def test_shipped_config_is_the_lessons_study_at_500_hz():
    check_parameter_file(CONFIG)
    table = node_parameters(CONFIG, ['plant', 'controller', 'reference_model',
                                     'reference_generator', 'lockstep_clock'])
    for node in table.values():
        assert node['rate_hz'] == 500.0
    plant = table['plant']
    assert PlantConfig(**{k: plant[k] for k in (
        'initial_output', 'schedule_times', 'schedule_a', 'schedule_b')}) == PlantConfig()
    model = table['reference_model']
    assert ReferenceModelConfig(model['a_m'], model['b_m'], model['initial_output']) == \
        ReferenceModelConfig()
    reference = dict(table['reference_generator'])
    del reference['rate_hz']
    assert ReferenceSignalConfig(**reference) == ReferenceSignalConfig()
    controller = table['controller']
    assert AdaptiveLawConfig(**{k: controller[k] for k in (
        'gamma_y', 'gamma_r', 'sign_b', 'initial_gain_y', 'initial_gain_r')}) == \
        AdaptiveLawConfig()
    assert table['lockstep_clock']['duration'] == 40.0
