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

import json
import os
from pathlib import Path
import subprocess
import sys
from typing import Any, Sequence, Union

from direct_str_ros.nodes.strict_yaml import load_strict
import rclpy
from rclpy.context import Context
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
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
        document = load_strict(text)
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


#: Wall seconds a probe process may take before the file counts as unreadable.
PROBE_TIMEOUT = 60.0


def node_parameters(path: Union[Path, Sequence[Path]], names: list[str],
                    namespace: str = '/') -> dict[str, dict]:
    """
    Return what parameter files give each of some nodes, exactly as rcl gives it to them.

    The probe runs in a child process of its own (:func:`probe`): a fresh process reads the
    files exactly as ``ros2 run`` would, and rclpy's node teardown, which now and then hangs
    in ``destroy_when_not_in_use`` after many contexts in one process, cannot hang the
    caller (the probe is killed after :data:`PROBE_TIMEOUT`).

    :param path: a file :func:`check_parameter_file` accepted, or several (later files
        override earlier ones, as with several ``--params-file`` arguments)
    :param names: the nodes' names
    :param namespace: the nodes' namespace
    :return: ``{node name: {parameter: value}}``, without the parameters rclpy declares on
        every node (``use_sim_time``, ``start_type_description_service``)
    :raises ParametersFileError: if rcl cannot parse the file, or the probe fails
    """
    paths = [str(path)] if isinstance(path, (str, Path)) else [str(one) for one in path]
    request = json.dumps({'paths': paths, 'names': list(names), 'namespace': namespace})
    # The probe talks to nobody: with discovery off its participant meets no other, so
    # nothing another process does can reach it (a participant of a busy domain deadlocked
    # in Fast DDS's discovery once, eProsima/Fast-DDS #6502, and the probe timed out).
    environment = {key: value for key, value in os.environ.items()
                   if key != 'ROS_STATIC_PEERS'}
    environment['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'OFF'
    try:
        done = subprocess.run([sys.executable, '-m', 'direct_str_ros.tools.params_file'],
                              input=request, capture_output=True, text=True,
                              timeout=PROBE_TIMEOUT, env=environment)
    except subprocess.TimeoutExpired:
        raise ParametersFileError(f'{paths}: reading the parameters took more than '
                                  f'{PROBE_TIMEOUT:g} s') from None
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ['no output'])[-1]
        raise ParametersFileError(f'{", ".join(paths)}: {last}')
    return json.loads(done.stdout)


def probe(paths: Sequence[str], names: list[str], namespace: str) -> dict[str, dict]:
    """
    Read what rcl gives each node from the files, in this process (see node_parameters).

    :param paths: the parameter files
    :param names: the nodes' names
    :param namespace: the nodes' namespace
    :return: ``{node name: {parameter: value}}``
    :raises ParametersFileError: if rcl cannot parse the files
    """
    arguments = ['--ros-args']
    for one in paths:
        arguments += ['--params-file', str(one)]
    context = Context()
    try:
        rclpy.init(context=context, args=arguments)
    except _rclpy.RCLError as error:
        raise ParametersFileError(f'rcl cannot parse it: {error}') from None
    result = {}
    try:
        # The parameters rclpy declares on every node (use_sim_time, ...), whatever the file.
        plain = Node('params_file_probe', context=context, start_parameter_services=False,
                     enable_rosout=False)
        builtin = set(plain.get_parameters_by_prefix(''))
        for name in names:
            node = Node(name, namespace=namespace, context=context,
                        automatically_declare_parameters_from_overrides=True,
                        start_parameter_services=False, enable_rosout=False)
            result[name] = {key: parameter.value for key, parameter in
                            node.get_parameters_by_prefix('').items() if key not in builtin}
    finally:
        context.try_shutdown()  # the process ends here: no node teardown to wait for
    return result


if __name__ == '__main__':
    # The probe process of node_parameters: a request on stdin, the answer on stdout.
    request = json.loads(sys.stdin.read())
    try:
        answer = probe(request['paths'], request['names'], request['namespace'])
    except ParametersFileError as error:
        print(error, file=sys.stderr)
        sys.exit(2)
    # Arrays come back as array.array or numpy: make them lists.
    print(json.dumps({name: {key: list(value) if hasattr(value, '__len__') and
                             not isinstance(value, str) else value
                             for key, value in values.items()}
                      for name, values in answer.items()}))
    sys.stdout.flush()
    os._exit(0)  # skip interpreter teardown: nothing to clean up, nothing to hang on
