"""The loop across two hosts (network namespaces joined by a veth): lockstep, byte for byte."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

from direct_str_ros.offline.sampled_loop import Scenario, simulate
from direct_str_ros.tools.results import write_csv
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'scripts'))
import two_hosts  # noqa: E402, I100, I202


def namespaces_available() -> str:
    """Return why network namespaces cannot be made here, or '' if they can."""
    if os.geteuid() != 0:
        return 'network namespaces need root'
    if shutil.which('ip') is None:
        return "the 'ip' command (iproute2) is not installed"
    probe = subprocess.run(['ip', 'netns', 'add', 'dsr_probe'], capture_output=True, text=True,
                           timeout=30)
    subprocess.run(['ip', 'netns', 'del', 'dsr_probe'], capture_output=True, timeout=30)
    return '' if probe.returncode == 0 else f'ip netns add failed: {probe.stderr.strip()}'


REASON = namespaces_available()


@pytest.mark.slow
@pytest.mark.skipif(bool(REASON), reason=REASON)
def test_lockstep_across_two_hosts_is_byte_identical_to_one_host(tmp_path):
    domain = int(os.environ['ROS_DOMAIN_ID'])
    with two_hosts.two_hosts():
        results = two_hosts.run_lockstep(tmp_path, duration=2.0, rate=100.0, domain=domain)
    expected = tmp_path / 'expected.csv'
    write_csv(expected, simulate(Scenario(rate_hz=100.0, duration=2.0)))
    assert results.read_bytes() == expected.read_bytes()
    listed = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True, timeout=30)
    assert not any(host in listed.stdout for host in two_hosts.HOSTS)  # cleaned up


def test_without_root_the_script_refuses_clearly(monkeypatch):
    monkeypatch.setattr(os, 'geteuid', lambda: 1000)
    with pytest.raises(two_hosts.HostsUnavailable, match='need root'):
        with two_hosts.two_hosts():
            pass
