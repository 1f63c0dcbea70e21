"""
Reading ROS 2 parameter files (the ``--params-file`` format) without ROS.

The format is the one ``ros2 run ... --ros-args --params-file FILE`` takes::

    plant:                      # a node name (a leading '/' or a namespace is allowed)
      ros__parameters:
        schedule_times: [0.0, 20.0]
    /**:                        # every node
      ros__parameters:
        rate_hz: 500.0

Nested mappings under ``ros__parameters`` are parameter groups, flattened with dots.
"""

from pathlib import Path
from typing import Any

import yaml

#: The section that applies to every node.
WILDCARD = '/**'


class ParametersFileError(ValueError):
    """A parameter file is missing, unreadable, or not in the ROS 2 format."""


def _flatten(prefix: str, values: dict, out: dict[str, Any]) -> None:
    for key, value in values.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            _flatten(f'{name}.', value, out)
        else:
            out[name] = value


def parse_parameters(text: str, source: str = '<text>') -> dict[str, dict[str, Any]]:
    """
    Parse parameter-file text into ``{node name: {parameter: value}}``.

    Node names lose their namespace and leading slash; the wildcard section is ``'/**'``.

    :param text: the YAML text
    :param source: where it came from, for error messages
    :return: the parameters of each section
    :raises ParametersFileError: if the text is not a ROS 2 parameter file
    """
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ParametersFileError(f'{source}: not valid YAML: {error}') from None
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise ParametersFileError(
            f'{source}: the top level must map node names to sections, '
            f'got {type(document).__name__}')
    table: dict[str, dict[str, Any]] = {}
    for key, section in document.items():
        node = str(key)
        if node not in (WILDCARD, '**'):
            node = node.rstrip('/').rsplit('/', 1)[-1]
        else:
            node = WILDCARD
        if not isinstance(section, dict) or not isinstance(section.get('ros__parameters'), dict):
            raise ParametersFileError(
                f"{source}: section '{key}' must contain a 'ros__parameters' mapping")
        extra = set(section) - {'ros__parameters'}
        if extra:
            raise ParametersFileError(
                f"{source}: section '{key}' has keys other than 'ros__parameters': "
                f'{sorted(extra)}')
        values = table.setdefault(node, {})
        _flatten('', section['ros__parameters'], values)
    return table


def load_parameters(path: Path) -> dict[str, dict[str, Any]]:
    """
    Read a parameter file; see :func:`parse_parameters`.

    :param path: the file
    :return: the parameters of each section
    :raises ParametersFileError: if the file cannot be read or parsed
    """
    try:
        text = Path(path).read_text(encoding='utf-8')
    except OSError as error:
        raise ParametersFileError(f'{path}: cannot read parameter file: {error}') from None
    return parse_parameters(text, str(path))


def parameters_for(table: dict[str, dict[str, Any]], node: str) -> dict[str, Any]:
    """
    Return the parameters a node takes from a parsed file: the wildcard, then its own.

    :param table: the result of :func:`parse_parameters`
    :param node: the node's name
    :return: parameter values by name
    """
    values = dict(table.get(WILDCARD, {}))
    values.update(table.get(node, {}))
    return values
