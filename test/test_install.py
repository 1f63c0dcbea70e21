"""
The ROS way: ``colcon build`` installs every executable where ``ros2 run`` finds it.

``ros2 run PKG EXE`` looks PKG's prefix up in the ament index and executes
``PREFIX/lib/PKG/EXE``; ros2cli is not installable here, so the test does exactly that.
"""

import os
from pathlib import Path
import shutil
import subprocess
import sys

from direct_str_ros.tools.processes import stop
from helpers import Driver, spin_until
import pytest

PACKAGE = 'direct_str_ros'
SOURCE = Path(__file__).resolve().parents[1]
EXECUTABLES = ('plant', 'reference_generator', 'reference_model', 'controller',
               'lockstep_clock', 'loop', 'run_scenario', 'record')
pytestmark = pytest.mark.slow  # a colcon build
COLCON = shutil.which('colcon', path=os.path.dirname(sys.executable)) or shutil.which('colcon')


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    if COLCON is None:
        pytest.fail('colcon is not installed (pip install colcon-common-extensions)')
    work = tmp_path_factory.mktemp('colcon')
    # Build from a copy so that nothing (build/, install/, log/) lands in the source tree.
    source = work / 'src' / PACKAGE
    shutil.copytree(SOURCE, source, ignore=shutil.ignore_patterns(
        '.git', '.venv', '__pycache__', '*.egg-info', 'build', 'install', 'log', 'results'))
    listed = subprocess.run([COLCON, 'list'], cwd=work, capture_output=True, text=True,
                            timeout=120)
    assert f'{PACKAGE}\tsrc/{PACKAGE}\t(ros.ament_python)' in listed.stdout, listed
    built = subprocess.run([COLCON, '--log-base', 'log', 'build', '--event-handlers',
                            'console_direct-'], cwd=work, capture_output=True, text=True,
                           timeout=600)
    assert built.returncode == 0, built.stdout + built.stderr
    return work / 'install'


def sourced(install: Path, command: str) -> list[str]:
    """Return a bash command line that sources the workspace, then runs ``command``."""
    return ['bash', '-c', f'source {install}/setup.bash && {command}']


def test_every_executable_lands_in_lib(install):
    lib = install / PACKAGE / 'lib' / PACKAGE
    for name in EXECUTABLES:
        assert (lib / name).is_file(), name
        assert os.access(lib / name, os.X_OK), name


def test_ament_index_marker_package_xml_and_config_are_installed(install):
    share = install / PACKAGE / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()
    assert (share / PACKAGE / 'package.xml').is_file()
    assert (share / PACKAGE / 'config' / 'lesson_study.yaml').is_file()


def test_installed_nodes_read_their_parameter_schemas_from_the_installed_package(install):
    found = subprocess.run(sourced(install, (
        f'{sys.executable} -c "from direct_str_ros.nodes import lockstep_clock_node, '
        'parameters, plant_node, reference_generator_node as g; '
        'print(*(m.SCHEMA.path for m in (lockstep_clock_node, plant_node, g)), '
        'parameters.SAMPLING_SCHEMA.path)"')), capture_output=True, text=True, timeout=60,
        cwd=install)  # not the source tree: the installed package
    assert found.returncode == 0, found.stderr
    paths = [Path(path) for path in found.stdout.split()]
    assert [path.name for path in paths] == [
        'lockstep_clock.yaml', 'plant.yaml', 'reference_generator.yaml', 'sampling.yaml']
    for path in paths:
        assert path.is_file() and install in path.parents, path


def test_ament_index_finds_the_package_prefix(install):
    found = subprocess.run(sourced(install, (
        f'{sys.executable} -c "from ament_index_python.packages import get_package_prefix; '
        f"print(get_package_prefix('{PACKAGE}'))\"")), capture_output=True, text=True,
        timeout=60)
    assert found.returncode == 0, found.stderr
    assert Path(found.stdout.strip()) == install / PACKAGE


ROS2_RUN = """#!/usr/bin/env bash
# What `ros2 run PKG EXE ARGS...` does: find PKG's prefix in the ament index, exec the file.
set -e
source "{install}/setup.bash"
prefix=$("{python}" -c 'import sys
from ament_index_python.packages import get_package_prefix
print(get_package_prefix(sys.argv[1]))' "$1")
executable="$prefix/lib/$1/$2"
shift 2
exec "$executable" "$@"
"""


def ros2_run(install: Path, executable: str, *arguments: str) -> list[str]:
    """Return the command line of ``ros2 run direct_str_ros EXECUTABLE ARGUMENTS``."""
    script = install.parent / 'ros2_run'
    if not script.exists():
        script.write_text(ROS2_RUN.format(install=install, python=sys.executable))
        script.chmod(0o755)
    return [str(script), PACKAGE, executable, *arguments]


def test_installed_node_refuses_an_invalid_parameter_file(install, tmp_path):
    params = tmp_path / 'bad.yaml'
    params.write_text('reference_model:\n  ros__parameters:\n    a_m: 0.5\n')
    result = subprocess.run(
        ros2_run(install, 'reference_model', '--ros-args', '--params-file', str(params)),
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "'a_m' = 0.5 is invalid: must be < 0" in result.stderr


def test_installed_node_runs_with_the_shipped_config_and_stops_on_ctrl_c(
        install, ros, processes):
    config = install / PACKAGE / 'share' / PACKAGE / 'config' / 'lesson_study.yaml'
    process = subprocess.Popen(
        ros2_run(install, 'reference_generator', '--ros-args', '--params-file', str(config),
                 '-r', '__ns:=/installed_test'),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    processes.append(process)
    driver = ros.node(Driver(ros.context, listen_to=('/installed_test/reference',)))
    spin_until(ros.executor(driver),
               lambda: len(driver.received['/installed_test/reference']) >= 5,
               timeout=60.0, what='samples from the installed reference_generator')
    samples = driver.received['/installed_test/reference']
    assert all(0.65 - 1e-9 <= r <= 1.35 + 1e-9 for r in samples)
    assert stop([process]) == [0], process.stdout.read()


def test_installed_run_scenario_writes_results(install, tmp_path):
    result = subprocess.run(
        ros2_run(install, 'run_scenario', '--duration', '0.5', '--rate', '100',
                 '--output-dir', str(tmp_path), '--quiet', '--no-plot'),
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert 'RMS tracking error for t >= 25 s' in result.stdout
    assert len((tmp_path / 'results.csv').read_text().splitlines()) == 51
