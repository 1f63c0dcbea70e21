"""
ROS 2 parameter files (the ``--params-file`` format): checked at the boundary, read by rcl.

The format is the one ``ros2 run ... --ros-args --params-file FILE`` takes::

    plant:                      # a node name; '/plant', '/ns/plant' and '/**/plant' work too
      ros__parameters:
        schedule_times: [0.0, 20.0]
    /**:                        # every node
      ros__parameters:
        rate_hz: 500.0

:func:`check_parameter_file` refuses what is not such a file with a one-line reason (unreadable,
not UTF-8, not YAML, duplicate keys, a section without ``ros__parameters``).
:func:`node_parameters` then asks rcl itself what the file gives one node: a probe node of
that name in a context initialised with ``--ros-args --params-file FILE`` declares every
override it receives, so node sections, namespaces and wildcards match exactly as they do for
a node started with ``ros2 run``.
"""

from pathlib import Path
from typing import Any, Sequence, Union

import rclpy
from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
import yaml

#: The section that applies to every node.
WILDCARD = '/**'


class ParametersFileError(ValueError):
    """A parameter file is missing, unreadable, or not in the ROS 2 format."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """A YAML loader that refuses a key given twice in one mapping (YAML keeps the last)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key!r}', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def _flatten(prefix: str, values: dict, out: dict[str, Any]) -> None:
    for key, value in values.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten(f'{name}.', value, out)
        else:
            out[name] = value


def check_parameter_file(path: Path) -> dict[str, dict[str, Any]]:
    """
    Check that a file is a ROS 2 parameter file; return each section's parameters.

    :param path: the file
    :return: ``{section key: {parameter: value}}`` (groups flattened with dots), for
        checking which sections and parameters the file has
    :raises ParametersFileError: naming the file and what is wrong with it
    """
    try:
        text = Path(path).read_text(encoding='utf-8')
    except UnicodeDecodeError as error:
        raise ParametersFileError(f'{path}: not UTF-8 text ({error.reason} at byte '
                                  f'{error.start})') from None
    except OSError as error:
        raise ParametersFileError(
            f'{path}: cannot read parameter file: {error.strerror}') from None
    try:
        document = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as error:
        raise ParametersFileError(f'{path}: not valid YAML: {error}'.replace('\n', ' ')) \
            from None
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise ParametersFileError(
            f'{path}: the top level must map node names to sections, '
            f'got {type(document).__name__}')
    sections: dict[str, dict[str, Any]] = {}
    for key, section in document.items():
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ParametersFileError(
                f"{path}: section '{key}' must contain a 'ros__parameters' mapping")
        extra = set(section) - {'ros__parameters'}
        if extra:
            raise ParametersFileError(
                f"{path}: section '{key}' has keys other than 'ros__parameters': "
                f'{sorted(extra)}')
        values: dict[str, Any] = {}
        _flatten('', section['ros__parameters'], values)
        sections[str(key)] = values
    return sections


def node_parameters(path: Union[Path, Sequence[Path]], names: list[str],
                    namespace: str = '/') -> dict[str, dict]:
    """
    Return what parameter files give each of some nodes, exactly as rcl gives it to them.

    :param path: a file :func:`check_parameter_file` accepted, or several (later files
        override earlier ones, as with several ``--params-file`` arguments)
    :param names: the nodes' names
    :param namespace: the nodes' namespace
    :return: ``{node name: {parameter: value}}``, without the parameters rclpy declares on
        every node (``use_sim_time``, ``start_type_description_service``)
    :raises ParametersFileError: if rcl cannot parse the file
    """
    paths = [path] if isinstance(path, (str, Path)) else list(path)
    arguments = ['--ros-args']
    for one in paths:
        arguments += ['--params-file', str(one)]
    context = Context()
    try:
        rclpy.init(context=context, args=arguments)
    except _rclpy.RCLError as error:
        raise ParametersFileError(f'{path}: rcl cannot parse it: {error}') from None
    result = {}
    try:
        # The parameters rclpy declares on every node (use_sim_time, ...), whatever the file.
        plain = Node('params_file_probe', context=context, start_parameter_services=False,
                     enable_rosout=False)
        builtin = set(plain.get_parameters_by_prefix(''))
        plain.destroy_node()
        for name in names:
            probe = Node(name, namespace=namespace, context=context,
                         automatically_declare_parameters_from_overrides=True,
                         start_parameter_services=False, enable_rosout=False)
            try:
                result[name] = {key: parameter.value for key, parameter in
                                probe.get_parameters_by_prefix('').items()
                                if key not in builtin}
            finally:
                probe.destroy_node()
    finally:
        context.try_shutdown()
    return result
