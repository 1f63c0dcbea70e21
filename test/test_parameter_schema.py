"""
The parameter schemas: each parameter written once, declared from it exactly as written.

The shipped files are read here with plain ``yaml.safe_load``, independently of the loader,
and compared with what the nodes declare (``ros2 param describe`` reads the same
descriptors); the defaults of the configuration sections are the core dataclasses' own
(instances built here); broken files are refused with the file and the entry named.
"""

import collections.abc
from dataclasses import fields
import math
from pathlib import Path
import re
import typing

from direct_str_ros.core import divergence
from direct_str_ros.core.adaptive_law import AdaptiveLawConfig
from direct_str_ros.core.control_law import ControlLawConfig
from direct_str_ros.core.control_limits import ControlLimitsConfig
from direct_str_ros.core.controller import ControllerConfig, ExcitationConfig
from direct_str_ros.core.direct_str import DirectStrConfig
from direct_str_ros.core.plant import PlantConfig
from direct_str_ros.core.reference_signal import ReferenceSignalConfig
from direct_str_ros.core.validation import ParameterError
from direct_str_ros.nodes import controller_node, lockstep_clock_node, parameters, plant_node
from direct_str_ros.nodes import reference_generator_node, reference_model_node
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.lockstep_clock_node import LockstepClock
from direct_str_ros.nodes.parameter_schema import (
    config_from, load_schema, SchemaError, TYPES)
from direct_str_ros.nodes.parameters import parameter_values
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.nodes.reference_generator_node import ReferenceGeneratorNode
from direct_str_ros.nodes.reference_model_node import ReferenceModelNode
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml

SCHEMAS = Path(__file__).resolve().parents[1] / 'direct_str_ros' / 'nodes' / 'schema'
#: Each shipped schema and the module-level schema its node loaded from it.
LOADED = {'sampling': parameters.SAMPLING_SCHEMA, 'plant': plant_node.SCHEMA,
          'reference_generator': reference_generator_node.SCHEMA,
          'lockstep_clock': lockstep_clock_node.SCHEMA, 'controller': controller_node.SCHEMA,
          'reference_model': reference_model_node.SCHEMA}
#: The controller's sections: it declares every one of them with either law.
CONTROLLER = [('sampling', 'sampling'), ('sampling', 'inputs')] + [
    ('controller', section) for section in (
        'lifecycle', 'control_law', 'adaptive_law', 'controller', 'control_limits',
        'excitation', 'divergence', 'direct_str', 'gain_store')]
#: The converted nodes, the schema sections each declares, and the parameters it starts with.
NODES = {
    'plant': (PlantNode, [('sampling', 'sampling'), ('sampling', 'inputs'),
                          ('plant', 'plant')], {}),
    'reference_generator': (ReferenceGeneratorNode, [
        ('sampling', 'sampling'), ('reference_generator', 'reference_generator')], {}),
    'lockstep_clock': (LockstepClock, [('lockstep_clock', 'lockstep_clock')], {}),
    'controller': (ControllerNode, CONTROLLER, {}),
    'controller, law direct_str': (ControllerNode, CONTROLLER, {'law': 'direct_str'}),
    'reference_model': (ReferenceModelNode, [
        ('sampling', 'sampling'), ('sampling', 'inputs'), ('reference_model', 'reference_model')],
        {}),
}
#: rclpy's own parameters.
RCLPY_OWN = {'use_sim_time', 'start_type_description_service'}
#: The annotation each schema type stands for, written out here (the oracle of the field
#: types; the loader has its own rule).
ANNOTATIONS = {'double': {float}, 'integer': {int}, 'bool': {bool}, 'string': {str},
               'double_array': {typing.Sequence[float], tuple[float, ...]},
               'integer_array': {typing.Sequence[int], tuple[int, ...]},
               'string_array': {typing.Sequence[str], tuple[str, ...]}}
ROS_TYPES = {'double': Parameter.Type.DOUBLE, 'integer': Parameter.Type.INTEGER,
             'bool': Parameter.Type.BOOL, 'string': Parameter.Type.STRING,
             'double_array': Parameter.Type.DOUBLE_ARRAY,
             'integer_array': Parameter.Type.INTEGER_ARRAY,
             'string_array': Parameter.Type.STRING_ARRAY}


def raw(name: str) -> dict:
    """Return a shipped schema file as plain YAML reads it."""
    return yaml.safe_load((SCHEMAS / f'{name}.yaml').read_text())


def config_class(dotted: str) -> type:
    """Return the dataclass a section names, looked up by hand."""
    module, _, name = dotted.rpartition('.')
    return getattr(__import__(module, fromlist=[name]), name)


def expected_entries(schema: str, section: str) -> dict[str, dict]:
    """Return each parameter of a section as the file says: text formatted, default found."""
    constants = LOADED[schema].constants
    body = raw(schema)[section]
    instance = config_class(body['config'])() if 'config' in body else None
    found = {}
    for name, entry in body['parameters'].items():
        default = getattr(instance, name) if instance is not None else entry['default']
        if instance is None and entry['type'] in ('double', 'integer') and \
                isinstance(default, str):  # a constant of the code, by name
            default = constants[default]
        bounds = entry.get('range')
        found[name] = {
            'type': ROS_TYPES[entry['type']],
            # an empty array is declared not set (ROS 2 has none): the node reads None
            'default': (list(default) or None) if isinstance(default, (list, tuple))
            else default,
            'description': entry['description'].format(**constants),
            'constraints': entry.get('constraints', '').format(**constants),
            'read_only': entry.get('read_only', False),
            'range': None if bounds is None else [
                constants.get(bounds[key], bounds[key]) if isinstance(bounds[key], str)
                else bounds[key] for key in ('from', 'to', 'step') if key in bounds]}
    return found


def test_every_shipped_schema_is_loaded_by_its_node():
    assert sorted(path.stem for path in SCHEMAS.glob('*.yaml')) == sorted(LOADED)
    for name, schema in LOADED.items():
        assert Path(schema.path) == SCHEMAS / f'{name}.yaml'


@pytest.mark.parametrize('name', list(NODES))
def test_node_declares_exactly_its_schema_with_descriptors_and_defaults(ros, name):
    node_class, sections, overrides = NODES[name]
    node = ros.node(node_class(context=ros.context, parameter_overrides=[
        Parameter(parameter, value=value) for parameter, value in overrides.items()]))
    expected = {}
    for schema, section in sections:
        expected.update(expected_entries(schema, section))
    declared = node.get_parameters_by_prefix('')
    assert sorted(parameter for parameter in declared if parameter not in RCLPY_OWN
                  and not parameter.startswith('qos_overrides.')) == sorted(expected)
    for parameter, entry in expected.items():
        descriptor = node.describe_parameter(parameter)
        value = declared[parameter].value
        value = list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') \
            else value
        if parameter in overrides:
            value = entry['default']  # (what the node was started with; the rest as declared)
        assert (descriptor.type, value) == (entry['type'].value, entry['default']), parameter
        assert isinstance(value, type(entry['default'])), parameter  # 100.0, never 100
        assert descriptor.description == entry['description'], parameter
        assert descriptor.additional_constraints == entry['constraints'], parameter
        assert descriptor.read_only == entry['read_only'], parameter
        floats = [[r.from_value, r.to_value] for r in descriptor.floating_point_range]
        integers = [[r.from_value, r.to_value, r.step] for r in descriptor.integer_range]
        assert floats + integers == ([] if entry['range'] is None else [entry['range']]), \
            parameter


@pytest.mark.parametrize('name', list(LOADED))
def test_config_entries_are_one_field_each_of_their_type(name):
    for section, body in raw(name).items():
        if 'config' not in body:
            assert all('default' in entry for entry in body['parameters'].values()), section
            continue
        config = config_class(body['config'])
        hints = typing.get_type_hints(config)
        for parameter, entry in body['parameters'].items():
            assert 'default' not in entry, (section, parameter)
            matching = [field for field in fields(config) if field.name == parameter]
            assert len(matching) == 1, (section, parameter)
            assert hints[parameter] in ANNOTATIONS[entry['type']], (section, parameter)
        # and config_from finds every field among the schema's parameters or the fields the
        # node passes itself (given)
        every = {parameter for other in raw(name).values() for parameter in other['parameters']}
        assert {field.name for field in fields(config)} <= every | set(body.get('given', [])), \
            section
        assert not set(body.get('given', [])) & set(body['parameters']), section


@pytest.mark.parametrize('name', list(LOADED))
def test_no_constant_of_the_code_is_copied_into_a_schema_as_a_number(name):
    text = (SCHEMAS / f'{name}.yaml').read_text()
    for constant, value in LOADED[name].constants.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        shorthand = re.sub(r'e\+0*', 'e', f'{value:g}')  # 1e12, as a person writes 1e+12
        for written in {f'{value:g}', str(value), repr(float(value)), shorthand}:
            assert not re.search(rf'(?<![\w.+-]){re.escape(written)}(?![\w.])', text), \
                (name, constant, written)
        assert f'{{{constant}' in text or constant in re.findall(r'\b[A-Z_]+\b', text), \
            (name, constant, 'a constant the schema never names')


def test_config_from_builds_the_dataclass_from_parameter_values():
    values = {field.name: getattr(PlantConfig(), field.name) for field in fields(PlantConfig)}
    values.update(rate_hz=100.0, noise_seed=7, schedule_times=[0.0, 5.0])
    built = config_from(PlantConfig, values)
    assert built == PlantConfig(noise_seed=7, schedule_times=(0.0, 5.0))
    assert config_from(ReferenceSignalConfig, {
        'waveform': 'step', 'offset': 0.0, 'amplitude': 2.0, 'angular_frequency': 0.0},
        step_time=3.0) == ReferenceSignalConfig('step', 0.0, 2.0, 0.0, 3.0)


def test_config_from_refuses_a_missing_field_and_a_bad_value_with_the_rule():
    values = {field.name: getattr(ReferenceSignalConfig(), field.name)
              for field in fields(ReferenceSignalConfig)}
    with pytest.raises(KeyError, match='ReferenceSignalConfig.step_time'):
        config_from(ReferenceSignalConfig, {k: v for k, v in values.items()
                                            if k != 'step_time'})
    with pytest.raises(ParameterError, match="'waveform' = 'saw' is invalid: must be one of"):
        config_from(ReferenceSignalConfig, {**values, 'waveform': 'saw'})


SELF_TUNER = """
law:
  parameters:
    law: {type: string, default: mrac, description: The law., read_only: true}
    sign_b: {type: integer, default: 1, description: Sign of b., read_only: true,
             range: {from: -1, to: 1, step: 2}}
direct_str:
  config: direct_str_ros.core.direct_str.DirectStrConfig
  parameters:
    str_order: {type: integer, description: n., read_only: true,
                range: {from: 1, to: MAX_STR_ORDER, step: 1}}
    str_delay: {type: integer, description: d0.}
    model_denominator_q: {type: double_array, description: A_m.}
    observer_q: {type: double_array, description: 'A_o; not set for d0 = 1.'}
    forgetting: {type: double, description: lambda., range: {from: 0.0, to: 1.0}}
    covariance_initial: {type: double, description: P(0).}
    covariance_max: {type: double, description: The bound of P.}
    initial_parameters: {type: double_array, description: theta(0).}
    leading_coefficient_min: {type: double, description: The floor of r0.}
"""


def test_an_empty_array_default_is_declared_not_set_and_built_as_the_field_default(
        ros, tmp_path):
    # What the controller needs: observer_q has no value in ROS 2 (no empty double array),
    # sign_b is a parameter of another section, and the law's section is declared alone.
    path = tmp_path / 'controller.yaml'
    path.write_text(SELF_TUNER)
    schema = load_schema(path, {'MAX_STR_ORDER': 10})
    assert schema['observer_q'].default is None
    node = ros.node(Node('schema_test', context=ros.context))
    schema.declare(node, ['law'])
    assert node.has_parameter('sign_b') and not node.has_parameter('str_order')
    schema.declare(node, ['direct_str'])
    assert node.describe_parameter('observer_q').type == Parameter.Type.DOUBLE_ARRAY.value
    values = parameter_values(node)
    assert values['observer_q'] is None
    assert config_from(DirectStrConfig, values) == DirectStrConfig()
    assert node.describe_parameter('str_order').integer_range[0].to_value == 10
    results = node.set_parameters([Parameter('str_delay', value=2),
                                   Parameter('observer_q', value=[0.5])])
    assert all(result.successful for result in results)
    assert config_from(DirectStrConfig, parameter_values(node)).observer_q == (0.5,)


PLANT = 'direct_str_ros.core.plant.PlantConfig'
ENTRY = '    {name}: {{type: {type}, description: D.{extra}}}\n'


def plant_section(**changed) -> str:
    """Return a whole plant section, one entry per field, with some entries replaced."""
    lines = [f'plant:\n  config: {PLANT}\n  parameters:\n']
    kinds = {float: 'double', int: 'integer', typing.Sequence[float]: 'double_array'}
    for name, hint in typing.get_type_hints(PlantConfig).items():
        if name in changed:
            if changed[name] is not None:
                lines.append(f'    {name}: {changed[name]}\n')
        else:
            lines.append(ENTRY.format(name=name, type=kinds[hint], extra=''))
    return ''.join(lines)


#: The self-tuner's schema above without constants (the broken cases give only BIG).
TUNER = SELF_TUNER.replace('MAX_STR_ORDER', '10')
#: A section whose config has a field the node passes itself.
GIVEN = ('c:\n  config: direct_str_ros.core.controller.ControllerConfig\n  given: {given}\n'
         '  parameters:\n    safe_control: {{type: double, description: D.}}\n')

BROKEN = [
    ('unknown entry key', 'c:\n  parameters:\n    x: {type: double, defualt: 1.0, '
     'description: D.}\n', 'c.x', "unknown keys ['defualt']"),
    ('unknown type', 'c:\n  parameters:\n    x: {type: float, default: 1.0, description: D.}\n',
     'c.x', "type 'float' must be one of"),
    ('no description', 'c:\n  parameters:\n    x: {type: double, default: 1.0}\n', 'c.x',
     'needs a description'),
    ('default of another type', 'c:\n  parameters:\n    x: {type: double, default: fast, '
     'description: D.}\n', 'c.x', "the default 'fast' is not of type double"),
    ('bool as integer', 'c:\n  parameters:\n    x: {type: integer, default: true, '
     'description: D.}\n', 'c.x', 'the default True is not of type integer'),
    ('no default without config', 'c:\n  parameters:\n    x: {type: double, description: D.}\n',
     'c.x', 'needs a default'),
    ('range of a string', 'c:\n  parameters:\n    x: {type: string, default: a, description: D.'
     ', range: {from: 0, to: 1}}\n', 'c.x', 'a string has no range'),
    ('float bound of an integer', 'c:\n  parameters:\n    x: {type: integer, default: 1, '
     'description: D., range: {from: 0.5, to: 2, step: 1}}\n', 'c.x',
     'range from 0.5 is not finite and of type integer'),
    ('integer beyond int64', 'c:\n  parameters:\n    x: {type: integer, default: 1, '
     'description: D., range: {from: 0, to: 9223372036854775808, step: 1}}\n', 'c.x',
     'range to 9223372036854775808 is not finite and of type integer'),
    ('integer default beyond int64', 'c:\n  parameters:\n    x: {type: integer, '
     'default: -9223372036854775809, description: D.}\n', 'c.x',
     'the default -9223372036854775809 is not of type integer'),
    ('integer range without step', 'c:\n  parameters:\n    x: {type: integer, default: 1, '
     'description: D., range: {from: 0, to: 2}}\n', 'c.x', "must give exactly ['from', 'to'"),
    ('infinite bound', 'c:\n  parameters:\n    x: {type: double, default: 1.0, '
     'description: D., range: {from: 0.0, to: .inf}}\n', 'c.x', 'range to inf is not finite'),
    ('from above to', 'c:\n  parameters:\n    x: {type: double, default: 1.0, '
     'description: D., range: {from: 2.0, to: 1.0}}\n', 'c.x', 'range from 2.0 exceeds to 1.0'),
    ('default outside range', 'c:\n  parameters:\n    x: {type: double, default: 5.0, '
     'description: D., range: {from: 0.0, to: BIG}}\n', 'c.x',
     'the default 5.0 lies outside the range (0.0, 4.0)'),
    ('default off the step', 'c:\n  parameters:\n    x: {type: integer, default: 0, '
     'description: D., range: {from: -1, to: 1, step: 2}}\n', 'c.x',
     'the default 0 lies outside the range (-1, 1, 2)'),
    ('unknown constant', 'c:\n  parameters:\n    x: {type: double, default: 1.0, '
     "description: D., constraints: '<= {MAX_ODER}'}\n", 'c.x',
     "constraints names {MAX_ODER}, not a constant of this schema ['BIG']"),
    ('attribute of a constant', 'c:\n  parameters:\n    x: {type: double, default: 1.0, '
     "description: 'D {BIG.real}.'}\n", 'c.x', 'description names {BIG.real}'),
    ('unknown constant bound', 'c:\n  parameters:\n    x: {type: double, default: 1.0, '
     'description: D., range: {from: 0.0, to: HUGE}}\n', 'c.x',
     "range to 'HUGE' is not a constant"),
    ('unmatched brace', 'c:\n  parameters:\n    x: {type: double, default: 1.0, '
     "description: 'D {BIG'}\n", 'c.x', "description 'D {BIG'"),
    ('duplicate key', 'c:\n  parameters:\n    x: {type: double, default: 1.0, description: D.}\n'
     '    x: {type: double, default: 2.0, description: D.}\n', '', "duplicate key 'x'"),
    ('parameter in two sections', 'c:\n  parameters:\n    x: {type: double, default: 1.0, '
     'description: D.}\nd:\n  parameters:\n    x: {type: double, default: 1.0, '
     'description: D.}\n', 'd.x', 'is also a parameter of an earlier section'),
    ('unknown section key', 'c:\n  config_class: x\n  parameters:\n    x: {type: double, '
     'default: 1.0, description: D.}\n', 'c', "unknown keys ['config_class']"),
    ('config outside the core', 'c:\n  config: os.path\n  parameters:\n    x: {type: double, '
     'description: D.}\n', 'c', "config 'os.path' must name a dataclass in direct_str_ros.core"),
    ('config that does not exist', 'c:\n  config: direct_str_ros.core.plant.PlantConfg\n'
     '  parameters:\n    x: {type: double, description: D.}\n', 'c',
     "config 'direct_str_ros.core.plant.PlantConfg' does not exist"),
    ('default repeated from the dataclass',
     plant_section(order='{type: integer, default: 1, description: D.}'), 'plant.order',
     'the default is the field of PlantConfig: do not repeat it here'),
    ('field of another type', plant_section(order='{type: double, description: D.}'),
     'plant.order', 'PlantConfig.order is int, not double'),
    ('no such field', plant_section() + '    schedule_c: {type: double, description: D.}\n',
     'plant.schedule_c', "PlantConfig has no field 'schedule_c'"),
    ('field without a parameter', plant_section(noise_seed=None), 'plant',
     "PlantConfig has fields without a parameter in the schema: ['noise_seed']"),
    ('not a mapping', '- a\n- b\n', '', 'must be a mapping of sections'),
    ('no parameters', 'c:\n  parameters: {}\n', 'c', "'parameters' must map at least one"),
    ('default neither of its type nor a constant', 'c:\n  parameters:\n    x: {type: integer, '
     'default: HUGE, description: D.}\n', 'c.x',
     "the default 'HUGE' is not of type integer nor a constant of this schema ['BIG']"),
    ('constant default of another type', 'c:\n  parameters:\n    x: {type: integer, '
     'default: BIG, description: D.}\n', 'c.x', 'the default 4.0 is not of type integer'),
    ('shared field with another default', TUNER.replace('default: 1,', 'default: -1,'),
     'direct_str', 'DirectStrConfig.sign_b has the default 1, the parameter law.sign_b -1: '
     'a shared field needs one default'),
    ('shared field of another type', TUNER.replace(
        'sign_b: {type: integer, default: 1,', 'sign_b: {type: double, default: 1.0,').replace(
        'range: {from: -1, to: 1, step: 2}', 'range: {from: -1.0, to: 1.0}'),
     'direct_str', 'DirectStrConfig.sign_b is int, not double as the parameter law.sign_b'),
    ('given without config', 'c:\n  given: [x]\n  parameters:\n    x: {type: double, '
     'default: 1.0, description: D.}\n', 'c', "'given' names fields of the section's config"),
    ('given not a list', GIVEN.format(given='law'), 'c',
     "'given' 'law' must be a list of field names, each once"),
    ('given twice', GIVEN.format(given='[law, law, limits, excitation]'), 'c',
     'must be a list of field names, each once'),
    ('given not a field', GIVEN.format(given='[law, limits, excitation, limit]'), 'c',
     "ControllerConfig has no field 'limit' ('given')"),
    ('given and a parameter', GIVEN.format(given='[law, limits, excitation, safe_control]'),
     'c.safe_control', "is in 'given': the node passes it"),
    ('field neither a parameter nor given', GIVEN.format(given='[law, limits]'), 'c',
     "ControllerConfig has fields without a parameter in the schema: ['excitation']"),
]


@pytest.mark.parametrize('text, where, problem', [case[1:] for case in BROKEN],
                         ids=[case[0] for case in BROKEN])
def test_a_broken_schema_is_refused_naming_the_file_and_the_entry(tmp_path, text, where,
                                                                  problem):
    path = tmp_path / 'broken.yaml'
    path.write_text(text)
    with pytest.raises(SchemaError) as caught:
        load_schema(path, {'BIG': 4.0})
    assert caught.value.path == str(path)
    assert caught.value.where == where
    assert str(caught.value).startswith(f'{path}: {where + ": " if where else ""}')
    assert problem in str(caught.value)


def test_the_whole_plant_section_of_the_broken_cases_is_itself_valid(tmp_path):
    # (so that each broken case above is refused for its one change, not another)
    path = tmp_path / 'plant.yaml'
    path.write_text(plant_section())
    schema = load_schema(path)
    assert schema.names() == [field.name for field in fields(PlantConfig)]
    assert schema['schedule_a'].default == PlantConfig().schedule_a


def test_the_valid_variants_of_the_broken_cases_load(tmp_path):
    # (each broken case above is refused for its one change)
    path = tmp_path / 'valid.yaml'
    path.write_text(TUNER)
    assert load_schema(path)['sign_b'].default == DirectStrConfig().sign_b
    path.write_text(GIVEN.format(given='[law, limits, excitation]'))
    schema = load_schema(path)
    assert schema.section('c').given == ('law', 'limits', 'excitation')
    assert schema['safe_control'].default == ControllerConfig().safe_control
    # a double's default may name a constant; a string's default is its text
    path.write_text('c:\n  parameters:\n    x: {type: double, default: BIG, description: D.}\n'
                    '    y: {type: string, default: BIG, description: D.}\n'
                    '    z: {type: integer, default: 3, description: D., '
                    'range: {from: 0, to: LIMIT, step: 1}}\n')
    schema = load_schema(path, {'BIG': 4, 'LIMIT': 3})
    assert (schema['x'].default, schema['y'].default, schema['z'].bounds) == \
        (4.0, 'BIG', (0, 3, 1))
    assert isinstance(schema['x'].default, float)


@pytest.mark.parametrize('law', ['mrac', 'direct_str'])
def test_the_controller_builds_the_core_configurations_from_its_schema(ros, law):
    node = ros.node(ControllerNode(context=ros.context,
                                   parameter_overrides=[Parameter('law', value=law)]))
    values = parameter_values(node)
    assert values['observer_q'] is None  # declared not set, built as the field's default ()
    config, magnitude, choice = node.build_config(values)
    # the law's configuration: the shared ControllerConfig, and the self-tuner's with it
    controller, tuner = (config, None) if law == 'mrac' else config
    # the core's defaults, built here from the dataclasses
    assert controller == ControllerConfig(AdaptiveLawConfig(), ControlLimitsConfig(),
                                          ExcitationConfig(), 0.0)
    assert magnitude == divergence.DIVERGENCE_LIMIT == 1.0e6
    assert choice == ControlLawConfig(law)
    assert tuner == (DirectStrConfig() if law == 'direct_str' else None)
    # one parameter per field: sign_b reaches both laws, each value its field
    changed = {**values, 'sign_b': -1, 'initial_parameters': [-2.0, 0.0, 0.5, 0.0],
               'gamma_y': 2.5, 'control_max': 3.0, 'safe_control': 0.5,
               'excitation_window': 2.0, 'forgetting': 0.95, 'magnitude_limit': 1.0e3}
    config, magnitude, choice = node.build_config(changed)
    controller, tuner = (config, None) if law == 'mrac' else config
    assert controller == ControllerConfig(
        AdaptiveLawConfig(gamma_y=2.5, sign_b=-1), ControlLimitsConfig(control_max=3.0),
        ExcitationConfig(excitation_window=2.0), 0.5)
    assert magnitude == 1.0e3
    if law == 'direct_str':
        assert tuner == DirectStrConfig(sign_b=-1, initial_parameters=(-2.0, 0.0, 0.5, 0.0),
                                        forgetting=0.95)
    else:
        assert tuner is None


@pytest.mark.parametrize('changed, rule', [
    ({'str_order': 11}, "'str_order' = 11 is invalid: must be a whole number in 1..10"),
    ({'str_delay': 2}, "'observer_q' = [] is invalid: must have str_delay - 1 = 1"),
    ({'magnitude_limit': 2.0e12},
     "'magnitude_limit' = 2000000000000.0 is invalid: must be <= 1e+12"),
    ({'safe_control': 5.0, 'control_max': 1.0}, "'safe_control' = 5.0 is invalid"),
])
def test_the_controller_refuses_a_bad_value_with_the_rule(ros, changed, rule):
    node = ros.node(ControllerNode(context=ros.context,
                                   parameter_overrides=[Parameter('law', value='direct_str')]))
    with pytest.raises(ParameterError) as caught:
        node.build_config({**parameter_values(node), **changed})
    assert rule in str(caught.value)


def test_every_schema_type_is_a_ros_type_of_its_own():
    assert {kind: ros for kind, (ros, _) in TYPES.items()} == ROS_TYPES
    assert all(math.isfinite(spec.bounds[1]) for schema in LOADED.values()
               for spec in schema.parameters() if spec.bounds)
    assert isinstance(lockstep_clock_node.DEFAULT_SYNC_TOPICS, collections.abc.Sequence)
    assert list(lockstep_clock_node.DEFAULT_SYNC_TOPICS) == \
        raw('lockstep_clock')['lockstep_clock']['parameters']['sync_topics']['default']


def test_a_value_is_the_default_element_by_element_and_an_unset_array_is_empty():
    from direct_str_ros.nodes.controller_node import SCHEMA
    gamma, model, observer = SCHEMA['gamma_y'], SCHEMA['model_denominator_q'], \
        SCHEMA['observer_q']
    assert gamma.is_default(gamma.default) and not gamma.is_default(gamma.default + 1.0)
    assert model.is_default(list(model.default)) and model.is_default(tuple(model.default))
    assert not model.is_default([*model.default[:-1], 0.0]) and not model.is_default(None)
    assert observer.default is None  # declared not set
    assert observer.is_default([]) and observer.is_default(None)
    assert not observer.is_default([0.5])
