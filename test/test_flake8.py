"""The ament_flake8 check a generated ROS 2 package carries, with the ament settings."""

import subprocess
import sys

import pytest

# In a fresh process: flake8 forks workers, and a fork of this test process, full of the
# DDS threads earlier tests started, can deadlock (seen: the check hung in the full suite).
CHECK = ('import sys\n'
         'from ament_flake8.main import main_with_errors\n'
         'rc, errors = main_with_errors(argv=[])\n'
         "print('\\n'.join(errors))\n"
         'sys.exit(rc)\n')


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    result = subprocess.run([sys.executable, '-c', CHECK], capture_output=True, text=True,
                            timeout=240)
    errors = [line for line in result.stdout.splitlines() if line.startswith('./')]
    assert result.returncode == 0, f'Found {len(errors)} code style errors / warnings:\n' + \
        '\n'.join(errors) + result.stderr[-2000:]
