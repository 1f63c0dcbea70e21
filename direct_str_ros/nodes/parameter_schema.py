"""
Each node's parameters, described once in a schema file and declared from it.

A node's schema is ``nodes/schema/<node>.yaml`` (package data). It holds sections, each a
mapping of parameter names to their entry::

    plant:                                   # a section
      config: direct_str_ros.core.plant.PlantConfig
      parameters:
        order:
          type: integer                      # double, integer, bool, string, *_array
          description: Plant order n ...     # what ``ros2 param describe`` shows
          read_only: true                    # default false
          constraints: 1 <= it <= {MAX_ORDER}  # the rule in words
          range: {from: 1, to: MAX_ORDER, step: 1}

A section that names a core configuration dataclass (``config``) takes each parameter's
default from the dataclass field of the same name, which must exist and have the entry's
type: the default is written once, in the core, next to its rule (``__post_init__``). Every
field of the dataclass is a parameter of the schema: of its own section, of another one
(two dataclasses sharing a field, as ``sign_b``, share the parameter: the field's type and
default must then be the parameter's), or named in the section's ``given`` (the fields the
node builds itself and passes to :func:`config_from`, such as a part that is another
configuration). A section without ``config`` gives each default in the entry (``default``;
a double's or an integer's may name a constant of the code, as a range bound may). An empty
array default is declared *not set* (by its type alone): ROS 2 has no empty array, so the
node reads None and :func:`config_from` passes the field's default.

Constants of the code are never copied into a schema as numbers: the node passes a table of
the constants its schema may name, and ``{NAME}`` (with a format spec, ``{NAME:g}``) in a
description or a rule is formatted from it, as is a range bound given as a name. Anything
else wrong in a file (an unknown key, type or constant, a range outside its type, a default
outside its range, a field the dataclass does not have) is a :class:`SchemaError` naming the
file and the entry. Files are read once, when the node module is imported; declaring and
building a configuration read the parsed schema only.
"""

import collections.abc
from dataclasses import dataclass, Field, fields, is_dataclass, MISSING
import importlib
from importlib import resources
import math
from pathlib import Path
import string
import typing
from typing import Any, Iterable, Mapping, Optional, Union

from direct_str_ros.nodes.strict_yaml import load_strict
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
import yaml

#: The schema's type names, their ROS 2 type and the Python type of a value (of an entry).
TYPES = {
    'double': (Parameter.Type.DOUBLE, float),
    'integer': (Parameter.Type.INTEGER, int),
    'bool': (Parameter.Type.BOOL, bool),
    'string': (Parameter.Type.STRING, str),
    'double_array': (Parameter.Type.DOUBLE_ARRAY, float),
    'integer_array': (Parameter.Type.INTEGER_ARRAY, int),
    'string_array': (Parameter.Type.STRING_ARRAY, str),
}
#: The keys of a section and of an entry.
SECTION_KEYS = frozenset({'config', 'given', 'parameters'})
ENTRY_KEYS = frozenset({'type', 'description', 'read_only', 'constraints', 'range', 'default'})
#: The keys of a range, by type (a range exists for these two types only).
RANGE_KEYS = {'double': ('from', 'to'), 'integer': ('from', 'to', 'step')}
#: The values a ROS 2 integer parameter can take (int64).
INT64 = (-2 ** 63, 2 ** 63 - 1)
#: Where configuration dataclasses live: a schema names nothing else.
CONFIG_PACKAGE = 'direct_str_ros.core.'
#: The package directory of the schema files.
SCHEMA_DIRECTORY = 'schema'


class SchemaError(ValueError):
    """
    A schema file is broken; the message names the file and the entry.

    :param path: the schema file
    :param where: the entry (``section.parameter``) or the section, '' for the whole file
    :param problem: what is wrong, in words
    """

    def __init__(self, path: Union[str, Path], where: str, problem: str) -> None:
        self.path = str(path)
        self.where = where
        super().__init__(f'{path}: {where + ": " if where else ""}{problem}')


def describe(description: str, *, read_only: bool = False, constraints: str = '',
             float_range: Optional[tuple[float, float]] = None,
             int_range: Optional[tuple[int, int, int]] = None) -> ParameterDescriptor:
    """
    Build a :class:`ParameterDescriptor` the ros2 CLI shows with ``ros2 param describe``.

    :param description: what the parameter means, with its unit
    :param read_only: True if changing it at runtime makes no sense
    :param constraints: the validation rule, in words
    :param float_range: inclusive ``(from, to)`` for a double parameter
    :param int_range: inclusive ``(from, to, step)`` for an integer parameter
    :return: the descriptor
    """
    descriptor = ParameterDescriptor(
        description=description, read_only=read_only, additional_constraints=constraints)
    if float_range is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float_range[0], to_value=float_range[1], step=0.0)]
    if int_range is not None:
        descriptor.integer_range = [
            IntegerRange(from_value=int_range[0], to_value=int_range[1], step=int_range[2])]
    return descriptor


@dataclass(frozen=True)
class ParameterSpec:
    """One parameter as its schema describes it, constants formatted in, default resolved."""

    name: str
    section: str
    #: the schema's type name (a key of :data:`TYPES`)
    kind: str
    description: str
    read_only: bool
    constraints: str
    #: the default, None if the parameter is declared not set (an empty array)
    default: Any
    #: inclusive ``(from, to)`` of a double, ``(from, to, step)`` of an integer, or None
    bounds: Optional[tuple]

    def descriptor(self) -> ParameterDescriptor:
        """Return the descriptor ``ros2 param describe`` shows."""
        return describe(
            self.description, read_only=self.read_only, constraints=self.constraints,
            float_range=self.bounds if self.kind == 'double' else None,
            int_range=self.bounds if self.kind == 'integer' else None)

    def is_default(self, value: Any) -> bool:
        """Tell whether ``value`` is the default (an array's element by element)."""
        if self.default is None:  # declared not set: an empty array
            return value is None or len(value) == 0
        if self.kind.endswith('_array'):
            return value is not None and list(value) == list(self.default)
        return value == self.default

    def declared_value(self) -> Any:
        """Return what ``declare_parameter`` takes: the default, or the type if not set."""
        if self.default is None:
            return TYPES[self.kind][0]
        return list(self.default) if self.kind.endswith('_array') else self.default


@dataclass(frozen=True)
class Section:
    """A section of a schema: its parameters and the dataclass they configure, if any."""

    name: str
    config: Optional[type]
    parameters: tuple[ParameterSpec, ...]
    #: the fields of ``config`` the node passes to :func:`config_from` itself (no parameters)
    given: tuple[str, ...] = ()


@dataclass(frozen=True)
class Schema:
    """A node's parsed schema (:func:`load_schema`)."""

    path: str
    sections: tuple[Section, ...]
    #: the constants the file may name, by name
    constants: Mapping[str, Any]

    def __getitem__(self, name: str) -> ParameterSpec:
        """Return the parameter ``name``; raise KeyError naming the schema if it has none."""
        for section in self.sections:
            for spec in section.parameters:
                if spec.name == name:
                    return spec
        raise KeyError(f'{self.path} has no parameter {name!r}')

    def section(self, name: str) -> Section:
        """Return the section ``name``; raise KeyError naming the schema if it has none."""
        for section in self.sections:
            if section.name == name:
                return section
        raise KeyError(f'{self.path} has no section {name!r}')

    def parameters(self, sections: Optional[Iterable[str]] = None) -> list[ParameterSpec]:
        """
        Return the parameters of the given sections (all by default), in the file's order.

        :param sections: the sections' names
        :return: the parameters
        """
        chosen = self.sections if sections is None else [self.section(name)
                                                         for name in sections]
        return [spec for section in chosen for spec in section.parameters]

    def names(self, sections: Optional[Iterable[str]] = None) -> list[str]:
        """
        Return the names of the parameters of the given sections (all by default).

        :param sections: the sections' names
        :return: the names
        """
        return [spec.name for spec in self.parameters(sections)]

    def declare(self, node: Node, sections: Optional[Iterable[str]] = None) -> None:
        """
        Declare the parameters of the given sections (all by default) with their descriptors.

        :param node: the node
        :param sections: the sections' names (a node may declare some only in some modes)
        """
        for spec in self.parameters(sections):
            node.declare_parameter(spec.name, spec.declared_value(), spec.descriptor())


def config_from(config: type, values: Mapping[str, Any], **given: Any) -> Any:
    """
    Build a configuration dataclass from parameter values, one field per parameter.

    :param config: the dataclass; its ``__post_init__`` raises ParameterError naming a
        broken rule
    :param values: parameter values by name (a value not set, None, becomes the field's
        default)
    :param given: values of fields that are no parameters of the node
    :return: the configuration
    :raises KeyError: if a field has neither a parameter nor a given value (a programming
        error: the node's schema lacks it)
    """
    arguments = {}
    for field in fields(config):
        if field.name in given:
            arguments[field.name] = given[field.name]
        elif field.name in values:
            value = values[field.name]
            arguments[field.name] = _field_default(field) if value is None else value
        else:
            raise KeyError(f'{config.__name__}.{field.name} has no parameter value')
    return config(**arguments)


def schema_path(node: str) -> Path:
    """
    Return the path of a node's schema file in the installed package.

    :param node: the schema's name (the node's)
    :return: the path
    """
    return Path(str(resources.files('direct_str_ros.nodes') / SCHEMA_DIRECTORY
                    / f'{node}.yaml'))


def load_schema(node: Union[str, Path],
                constants: Optional[Mapping[str, Any]] = None) -> Schema:
    """
    Read and check a schema file; raise :class:`SchemaError` naming what is broken.

    :param node: the schema's name (``nodes/schema/<node>.yaml``), or a path to a file
    :param constants: the constants the file may name (``{NAME}`` in its text, a name as a
        range bound), by name
    :return: the parsed schema
    """
    path = node if isinstance(node, Path) else schema_path(node)
    constants = dict(constants or {})
    try:
        text = path.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as error:
        raise SchemaError(path, '', f'cannot be read: {error}') from None
    try:
        document = load_strict(text)
    except yaml.YAMLError as error:
        raise SchemaError(path, '', f'is not valid YAML: {error}') from None
    if not isinstance(document, dict) or not document:
        raise SchemaError(path, '', 'must be a mapping of sections')
    sections, seen = [], set()
    for name, body in document.items():
        section = _section(path, str(name), body, constants)
        for spec in section.parameters:
            if spec.name in seen:
                raise SchemaError(path, f'{name}.{spec.name}',
                                  'is also a parameter of an earlier section')
            seen.add(spec.name)
        sections.append(section)
    for section in sections:
        if section.config is not None:
            _check_fields(path, section, sections)
    return Schema(str(path), tuple(sections), constants)


def _check_fields(path: Path, section: Section, sections: list[Section]) -> None:
    """Check that each field of a section's config is a parameter of its type and default."""
    config, given = section.config, set(section.given)
    specs = {spec.name: spec for other in sections for spec in other.parameters}
    missing = [field.name for field in fields(config)
               if field.name not in specs and field.name not in given]
    if missing:
        raise SchemaError(path, section.name, f'{config.__name__} has fields without a '
                          f'parameter in the schema: {missing}')
    own = {spec.name for spec in section.parameters}
    hints = typing.get_type_hints(config)
    for field in fields(config):
        if field.name in own or field.name in given:
            continue
        spec = specs[field.name]  # a parameter of another section: one type, one default
        if not annotation_matches(spec.kind, hints[field.name]):
            raise SchemaError(path, section.name, f'{config.__name__}.{field.name} is '
                              f"{getattr(hints[field.name], '__name__', hints[field.name])}, "
                              f'not {spec.kind} as the parameter {spec.section}.{spec.name}')
        default = _field_default(field)
        if default is MISSING or _typed(path, section.name, spec.kind, default) != spec.default:
            shown = 'no default' if default is MISSING else f'the default {default!r}'
            raise SchemaError(path, section.name, f'{config.__name__}.{field.name} has '
                              f'{shown}, the parameter {spec.section}.{spec.name} '
                              f'{spec.default!r}: a shared field needs one default')


def _check_keys(path: Path, where: str, body: Any, allowed: frozenset, not_mapping: str,
                what: str) -> None:
    """Raise a SchemaError unless ``body`` is a mapping with only ``allowed`` keys."""
    if not isinstance(body, dict):
        raise SchemaError(path, where, not_mapping)
    unknown = sorted(set(body) - allowed)
    if unknown:
        raise SchemaError(path, where, f'unknown keys {unknown}; {what} has {sorted(allowed)}')


def _section(path: Path, name: str, body: Any, constants: Mapping[str, Any]) -> Section:
    _check_keys(path, name, body, SECTION_KEYS, 'a section must be a mapping with parameters',
                'a section')
    config = _config_class(path, name, body['config']) if 'config' in body else None
    entries = body.get('parameters')
    if not isinstance(entries, dict) or not entries:
        raise SchemaError(path, name, "'parameters' must map at least one name to its entry")
    config_fields = {field.name: field for field in fields(config)} if config else {}
    given = _given(path, name, body, config, config_fields, entries)
    specs = []
    for parameter, entry in entries.items():
        where = f'{name}.{parameter}'
        if not isinstance(parameter, str) or not parameter.isidentifier():
            raise SchemaError(path, where, 'a parameter name must be an identifier')
        specs.append(_entry(path, where, name, parameter, entry, config, config_fields,
                            constants))
    return Section(name, config, tuple(specs), given)


def _given(path: Path, name: str, body: dict, config: Optional[type],
           config_fields: dict[str, Field], entries: dict) -> tuple[str, ...]:
    """Return the section's ``given`` fields, checked: fields of its config, no parameters."""
    if 'given' not in body:
        return ()
    given = body['given']
    if config is None:
        raise SchemaError(path, name, "'given' names fields of the section's config, and the "
                          'section has none')
    if not isinstance(given, list) or not given or \
            not all(isinstance(field, str) for field in given) or len(set(given)) < len(given):
        raise SchemaError(path, name, f"'given' {given!r} must be a list of field names, "
                          'each once')
    for field in given:
        if field not in config_fields:
            raise SchemaError(path, name, f"{config.__name__} has no field {field!r} ('given')")
        if field in entries:
            raise SchemaError(path, f'{name}.{field}', "is in 'given': the node passes it, "
                              'it is no parameter of this section')
    return tuple(given)


def _config_class(path: Path, where: str, dotted: Any) -> type:
    if not isinstance(dotted, str) or not dotted.startswith(CONFIG_PACKAGE):
        raise SchemaError(path, where, f'config {dotted!r} must name a dataclass in '
                          f'{CONFIG_PACKAGE[:-1]} (module.Class)')
    module, _, cls = dotted.rpartition('.')
    try:
        found = getattr(importlib.import_module(module), cls)
    except (ImportError, AttributeError) as error:
        raise SchemaError(path, where, f'config {dotted!r} does not exist: {error}') from None
    if not (isinstance(found, type) and is_dataclass(found)):
        raise SchemaError(path, where, f'config {dotted!r} is not a dataclass')
    return found


def _entry(path: Path, where: str, section: str, name: str, entry: Any,
           config: Optional[type], config_fields: dict[str, Field],
           constants: Mapping[str, Any]) -> ParameterSpec:
    _check_keys(path, where, entry, ENTRY_KEYS,
                'an entry must be a mapping (type, description, ...)', 'an entry')
    kind = entry.get('type')
    if kind not in TYPES:
        raise SchemaError(path, where, f'type {kind!r} must be one of {list(TYPES)}')
    description = _text(path, where, 'description', entry.get('description'), constants)
    if not description:
        raise SchemaError(path, where, 'needs a description')
    constraints = _text(path, where, 'constraints', entry.get('constraints', ''), constants)
    read_only = entry.get('read_only', False)
    if not isinstance(read_only, bool):
        raise SchemaError(path, where, f'read_only {read_only!r} must be true or false')
    if config is not None:
        if 'default' in entry:
            raise SchemaError(path, where, f'the default is the field of {config.__name__}: '
                              'do not repeat it here')
        default = _field_default_of(path, where, name, kind, config, config_fields)
    elif 'default' not in entry:
        raise SchemaError(path, where, 'needs a default (its section names no config)')
    else:
        default = entry['default']
        if isinstance(default, str) and kind in RANGE_KEYS:  # a double or an integer
            if default not in constants:
                raise SchemaError(path, where, f'the default {default!r} is not of type {kind} '
                                  f'nor a constant of this schema {sorted(constants)}')
            default = constants[default]
    default = _typed(path, where, kind, default)
    bounds = _range(path, where, kind, entry['range'], constants) if 'range' in entry else None
    if bounds is not None and default is not None and not (
            bounds[0] <= default <= bounds[1]
            and (kind == 'double' or (default - bounds[0]) % bounds[2] == 0)):
        raise SchemaError(path, where, f'the default {default!r} lies outside the range '
                          f'{bounds!r}')
    return ParameterSpec(name, section, kind, description, read_only, constraints, default,
                         bounds)


def _text(path: Path, where: str, key: str, text: Any, constants: Mapping[str, Any]) -> str:
    if text is None:
        return ''
    if not isinstance(text, str):
        raise SchemaError(path, where, f'{key} must be text, not {text!r}')
    try:
        parsed = list(string.Formatter().parse(text))
    except ValueError as error:  # an unmatched brace
        raise SchemaError(path, where, f'{key} {text!r}: {error}') from None
    for _, field, spec, conversion in parsed:
        if field is None:
            continue
        if field not in constants:
            raise SchemaError(path, where, f'{key} names {{{field}}}, not a constant of this '
                              f'schema {sorted(constants)}')
        if conversion is not None or '{' in (spec or ''):
            raise SchemaError(path, where, f'{key}: {{{field}}} takes a format spec only')
    try:
        return text.format_map(constants)
    except ValueError as error:  # a format spec the constant's value refuses
        raise SchemaError(path, where, f'{key} {text!r}: {error}') from None


def _field_default(field: Field) -> Any:
    if field.default is not MISSING:
        return field.default
    if field.default_factory is not MISSING:
        return field.default_factory()
    return MISSING


def _field_default_of(path: Path, where: str, name: str, kind: str, config: type,
                      config_fields: dict[str, Field]) -> Any:
    if name not in config_fields:
        raise SchemaError(path, where, f'{config.__name__} has no field {name!r}')
    field = config_fields[name]
    default = _field_default(field)
    if default is MISSING:
        raise SchemaError(path, where, f'{config.__name__}.{name} has no default')
    hint = typing.get_type_hints(config)[name]
    if not annotation_matches(kind, hint):
        raise SchemaError(path, where, f'{config.__name__}.{name} is '
                          f"{getattr(hint, '__name__', hint)}, not {kind}")
    return default


def annotation_matches(kind: str, hint: Any) -> bool:
    """
    Return True if a dataclass field's annotation is the schema type ``kind``.

    :param kind: a schema type name
    :param hint: the resolved annotation (``float``, ``Sequence[float]``, ...)
    :return: True for ``double``/``float``, ``double_array``/``Sequence[float]`` and so on
    """
    element = TYPES[kind][1]
    if not kind.endswith('_array'):
        return hint is element
    origin, arguments = typing.get_origin(hint), typing.get_args(hint)
    if origin not in (tuple, list, collections.abc.Sequence):
        return False
    return arguments in ((element,), (element, Ellipsis))


def _typed(path: Path, where: str, kind: str, value: Any) -> Any:
    """Return the default in its Python type (int -> float for doubles), None if not set."""
    element = TYPES[kind][1]
    if kind.endswith('_array'):
        if not isinstance(value, (list, tuple)):
            raise SchemaError(path, where, f'the default {value!r} must be a list ({kind})')
        items = tuple(_scalar(path, where, kind, element, item) for item in value)
        return items or None  # ROS 2 has no empty array: declared not set
    return _scalar(path, where, kind, element, value)


def _scalar(path: Path, where: str, kind: str, element: type, value: Any) -> Any:
    if element is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if type(value) is not element or (element is int and not INT64[0] <= value <= INT64[1]):
        raise SchemaError(path, where, f'the default {value!r} is not of type {kind}')
    return value


def _range(path: Path, where: str, kind: str, given: Any,
           constants: Mapping[str, Any]) -> tuple:
    if kind not in RANGE_KEYS:
        raise SchemaError(path, where, f'a {kind} has no range (only double and integer do)')
    keys = RANGE_KEYS[kind]
    if not isinstance(given, dict) or sorted(given) != sorted(keys):
        raise SchemaError(path, where, f'the range of a {kind} must give exactly {list(keys)}')
    element = TYPES[kind][1]
    bounds = []
    for key in keys:
        value = given[key]
        if isinstance(value, str):
            if value not in constants:
                raise SchemaError(path, where, f'range {key} {value!r} is not a constant of '
                                  f'this schema {sorted(constants)}')
            value = constants[value]
        if element is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not element or not (
                math.isfinite(value) if element is float else INT64[0] <= value <= INT64[1]):
            raise SchemaError(path, where, f'range {key} {given[key]!r} is not finite and of '
                              f'type {kind}')
        bounds.append(value)
    if bounds[0] > bounds[1]:
        raise SchemaError(path, where, f'range from {bounds[0]!r} exceeds to {bounds[1]!r}')
    if kind == 'integer' and bounds[2] < 1:
        raise SchemaError(path, where, f'range step {bounds[2]!r} must be >= 1')
    return tuple(bounds)
