"""
The parameter tables of docs/interface.md are the nodes' own declarations, row for row.

Each node is built with its defaults and asked what it declares (``ros2 param list`` and
``ros2 param describe`` read the same): every declared parameter has exactly one row, every
row names a declared parameter, and the type, the default and whether it can change at
runtime are what the node says. The nodes declared from a schema (``nodes/schema/``) are
also checked against the schema itself: each entry has its row, with its type, default,
read-only flag and every number of its rule. So the reference cannot drift from the code.
"""

from pathlib import Path
import re

from direct_str_ros.nodes import controller_node, lockstep_clock_node, plant_node
from direct_str_ros.nodes import reference_generator_node, reference_model_node
from direct_str_ros.nodes.controller_node import ControllerNode
from direct_str_ros.nodes.lockstep_clock_node import LockstepClock
from direct_str_ros.nodes.parameters import SAMPLING_SCHEMA
from direct_str_ros.nodes.plant_node import PlantNode
from direct_str_ros.nodes.reference_generator_node import ReferenceGeneratorNode
from direct_str_ros.nodes.reference_model_node import ReferenceModelNode
import pytest
from rcl_interfaces.msg import ParameterType
import yaml

INTERFACE = Path(__file__).resolve().parents[1] / 'docs' / 'interface.md'
NODES = {'plant': PlantNode, 'reference_generator': ReferenceGeneratorNode,
         'reference_model': ReferenceModelNode, 'controller': ControllerNode,
         'lockstep_clock': LockstepClock}
#: The sampled-data nodes, which also have the table 'Every node'.
SAMPLED = ('plant', 'reference_generator', 'reference_model', 'controller')
#: rclpy's own parameters, not the package's (the qos_overrides.* are documented under QoS).
RCLPY_OWN = {'start_type_description_service'}
TYPES = {ParameterType.PARAMETER_BOOL: 'bool', ParameterType.PARAMETER_INTEGER: 'integer',
         ParameterType.PARAMETER_DOUBLE: 'double', ParameterType.PARAMETER_STRING: 'string',
         ParameterType.PARAMETER_DOUBLE_ARRAY: 'double[]',
         ParameterType.PARAMETER_STRING_ARRAY: 'string[]',
         ParameterType.PARAMETER_INTEGER_ARRAY: 'integer[]',
         ParameterType.PARAMETER_BOOL_ARRAY: 'bool[]'}
#: Each table of a node declared from a schema, and the schema.
SCHEMAS = {'every node': SAMPLING_SCHEMA, 'plant': plant_node.SCHEMA,
           'reference_generator': reference_generator_node.SCHEMA,
           'reference_model': reference_model_node.SCHEMA,
           'lockstep_clock': lockstep_clock_node.SCHEMA, 'controller': controller_node.SCHEMA}
#: A number in a rule (1e+12 and 1e12 alike).
NUMBER = re.compile(r'(?<!\w)(?<!\d\.)-?\d+(?:\.\d+)?(?:e[+-]?\d+)?(?!\w|\.\d)')


def tables() -> dict[str, dict[str, dict[str, str]]]:
    """Return the rows of each parameter table of docs/interface.md, by table name."""
    text = INTERFACE.read_text().split('## Parameters', 1)[1].split('\n## ', 1)[0]
    found: dict[str, dict[str, dict[str, str]]] = {}
    current = header = None
    for line in text.splitlines():
        title = re.match(r'^(Every node|`(\w+)`[^:]*):$', line)
        if title:
            current, header = title.group(2) or 'every node', None
            found[current] = {}
        elif current and line.startswith('| '):
            cells = [cell.strip() for cell in line.strip().strip('|').split('|')]
            if header is None:
                header = cells
            elif not set(cells[0]) <= {'-', ' '}:
                row = dict(zip(header, cells))
                # a row may document several parameters: `a_min`, `a_max` with -inf, inf
                names = [name.strip(' `') for name in row['name'].split(',')]
                defaults = [text.strip() for text in row['default'].split(', ')] \
                    if len(names) > 1 else [row['default']]
                for index, name in enumerate(names):
                    found[current][name] = {**row, 'default': defaults[index % len(defaults)]}
    return found


def documented_default(text: str):
    """Return the table's default as a value (as YAML reads it; inf and 1e-4 as numbers)."""
    if text == 'not set':  # declared without a default (an empty double array)
        return None
    try:
        return float(text)  # inf, 1e-4 (YAML 1.1 reads neither as a number)
    except ValueError:
        pass
    return yaml.safe_load(text.replace("''", '""'))


@pytest.mark.parametrize('name', list(NODES))
def test_each_declared_parameter_has_its_row_with_type_default_and_runtime(ros, name):
    node = ros.node(NODES[name](context=ros.context))
    rows = dict(tables()[name])
    if name in SAMPLED:
        rows.update({parameter: row for parameter, row in tables()['every node'].items()
                     if name != 'reference_generator'  # the node without inputs
                     or parameter not in SAMPLING_SCHEMA.names(['inputs'])})
    parameters = node.get_parameters_by_prefix('')  # (get_parameter refuses one not set)
    declared = {parameter for parameter in parameters
                if parameter not in RCLPY_OWN and not parameter.startswith('qos_overrides.')}
    assert sorted(declared - set(rows)) == [], f'{name}: declared but not in docs/interface.md'
    assert sorted(set(rows) - declared) == [], f'{name}: in docs/interface.md, not declared'
    for parameter in sorted(declared):
        row, descriptor = rows[parameter], node.describe_parameter(parameter)
        value = parameters[parameter].value
        assert row['type'] == TYPES[descriptor.type], (name, parameter)
        default = documented_default(row['default'])
        if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
            value = list(value)
        assert default == value, (name, parameter, row['default'], value)
        if 'runtime' in row:  # 'no' is read-only; 'yes' or a condition the node checks is not
            assert (row['runtime'] == 'no') == descriptor.read_only, \
                (name, parameter, row['runtime'])
        else:  # the lockstep clock's table: all fixed at start
            assert descriptor.read_only or parameter == 'use_sim_time', (name, parameter)


@pytest.mark.parametrize('table', list(SCHEMAS))
def test_each_schema_entry_has_its_row_with_type_default_runtime_and_numbers(table):
    rows = tables()[table]
    for spec in SCHEMAS[table].parameters():
        assert spec.name in rows, (table, spec.name, 'not in docs/interface.md')
        row = rows[spec.name]
        kind = spec.kind.replace('_array', '[]')
        assert row['type'] == kind, (table, spec.name)
        default = None if spec.default is None else \
            list(spec.default) if spec.kind.endswith('_array') else spec.default
        assert documented_default(row['default']) == default, (table, spec.name)
        if 'runtime' in row:
            assert (row['runtime'] == 'no') == spec.read_only, (table, spec.name)
        else:
            assert spec.read_only, (table, spec.name)
        # a bound of the code (MAX_ORDER, MAX_RATE_HZ, ...) changed: the table says so too
        documented = {float(number) for number in NUMBER.findall(row['rule'])}
        assert {float(number) for number in NUMBER.findall(spec.constraints)} <= documented, \
            (table, spec.name, spec.constraints, row['rule'])
