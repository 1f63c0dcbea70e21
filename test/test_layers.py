"""The layers: the core is plain Python without rclpy, and every concept has one home."""

import ast
from pathlib import Path
import subprocess
import sys

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'direct_str_ros'
CORE_MODULES = sorted(path.stem for path in (PACKAGE / 'core').glob('*.py')
                      if path.stem != '__init__')
ROS_PREFIXES = ('rclpy', 'rcl_interfaces', 'std_msgs', 'diagnostic_msgs', 'rosgraph_msgs',
                'std_srvs', 'direct_str_ros.nodes', 'direct_str_ros.tools')
#: The layers, each with those above it, which it must not import: tools import the nodes,
#: the nodes import the offline loop, the offline loop imports the core, never the reverse.
ABOVE = {'core': ('offline', 'nodes', 'tools'), 'offline': ('nodes', 'tools'),
         'nodes': ('tools',)}
LAYERED_FILES = sorted(str(path.relative_to(PACKAGE)) for layer in ABOVE
                       for path in (PACKAGE / layer).rglob('*.py'))


def imported_modules(path: Path) -> set[str]:
    """
    Return every module a file imports, at any depth (in a function too), and each name.

    ``from a.b import c`` gives ``a.b`` and ``a.b.c`` (``c`` may be a module).
    """
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f'{node.module}.{alias.name}' for alias in node.names)
    return names


@pytest.mark.parametrize('module', CORE_MODULES)
def test_core_module_imports_nothing_of_ros(module):
    imports = imported_modules(PACKAGE / 'core' / f'{module}.py')
    assert not [name for name in imports if name.startswith(ROS_PREFIXES)], imports


@pytest.mark.parametrize('file', LAYERED_FILES)
def test_no_module_imports_a_layer_above_its_own(file):
    above = [f'direct_str_ros.{layer}' for layer in ABOVE[Path(file).parts[0]]]
    upward = sorted(name for name in imported_modules(PACKAGE / file)
                    if any(name == layer or name.startswith(f'{layer}.') for layer in above))
    assert not upward, f'{file} imports {upward}'


def test_an_import_in_a_function_or_of_a_layers_package_is_seen(tmp_path):
    source = tmp_path / 'upward.py'
    source.write_text('def later():\n'
                      '    from direct_str_ros.tools.results import plot\n'
                      '    from direct_str_ros import tools\n')
    assert {'direct_str_ros.tools.results', 'direct_str_ros.tools'} <= imported_modules(source)
    clock = imported_modules(PACKAGE / 'nodes' / 'lockstep_clock_node.py')
    assert 'direct_str_ros.offline.results_file' in clock  # (imported in a method)


def in_a_fresh_interpreter(code: str) -> str:
    """Run ``code`` in a new Python (what importing really pulls in); return what it printed."""
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_importing_the_core_and_the_offline_loop_loads_no_rclpy():
    # A fresh interpreter: what importing them really pulls in, whatever they import.
    code = ('import sys\n'
            'import direct_str_ros.core.adaptive_law, direct_str_ros.core.plant\n'
            'import direct_str_ros.core.reference_model, direct_str_ros.core.reference_signal\n'
            'import direct_str_ros.core.matching, direct_str_ros.offline.sampled_loop\n'
            'import direct_str_ros.offline.continuous_study\n'
            'import direct_str_ros.core.direct_str, direct_str_ros.core.transfer_function\n'
            'import direct_str_ros.core.divergence, direct_str_ros.core.tracking_metrics\n'
            'import direct_str_ros.offline.results_file\n'
            "loaded = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'numba')]\n"
            'print(loaded)\n')
    assert in_a_fresh_interpreter(code).strip() == '[]'


def test_the_commands_start_without_the_libraries_only_some_runs_need():
    # scipy.linalg (0.2 s: the exact step of a plant above first order), rosbags (a bag) and
    # matplotlib (a figure) are imported where they are used, so that a node, run_scenario
    # and sweep start without them; each then loads when a run needs it (numba's import
    # takes the scipy package itself, 10 ms, not its linalg).
    code = ('import sys\n'
            'import direct_str_ros.tools.scenario, direct_str_ros.tools.sweep\n'
            'import direct_str_ros.tools.record\n'
            'def heavy():\n'
            "    return sorted({'scipy.linalg', 'rosbags', 'matplotlib'} & set(sys.modules))\n"
            'print(heavy())\n'
            'import numpy as np\n'
            'from direct_str_ros.core.transfer_function import zoh\n'
            'zoh(np.array([[-1.0, 0.0], [1.0, -2.0]]), np.array([1.0, 0.0]), 0.01)\n'
            'print(heavy())\n')
    assert in_a_fresh_interpreter(code).split('\n')[:2] == ['[]', "['scipy.linalg']"]


def test_the_core_has_each_concept_in_a_file_named_after_it():
    assert CORE_MODULES == ['adaptive_law', 'control_law', 'control_limits', 'controller',
                            'direct_str',
                            'discretization', 'divergence', 'exact_steps', 'excitation',
                            'law_interface', 'matching', 'measurement_channel', 'plant',
                            'reference_model',
                            'reference_signal',
                            'sample_period', 'self_tuning_controller', 'step_memo',
                            'tracking_metrics', 'transfer_function', 'validation']


def test_a_runs_own_domain_is_never_the_environments(monkeypatch):
    from direct_str_ros.tools import domain
    first = domain.take_free_domain()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(first))
    second = domain.take_free_domain()
    assert second != first
    assert domain.take_free_domain() == second  # held: the same one again
