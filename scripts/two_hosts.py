#!/usr/bin/env python3
"""
The loop on two hosts: plant, reference generator and model on one, the controller on the other.

The hosts are Linux network namespaces this script makes (it needs root) and joins with a
veth pair; DDS discovers only the other host, named in ``ROS_STATIC_PEERS``, with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: nothing is sent on any other interface (the
namespaces have none but their loopback and the veth). It runs the lesson's study across
them in lockstep (results.csv compared byte for byte with the one-host offline loop) and
on wall-clock time (RMS, and the sensor-to-actuation latency from the nodes' timing logs),
and removes the namespaces whatever happens. ``--rate-limit 1mbit`` shapes the link with a
token bucket (``tc tbf``; netem is not in every kernel).

    sudo .venv/bin/python scripts/two_hosts.py --duration 10 --wall-duration 5
"""

import argparse
from contextlib import contextmanager
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Iterator, Optional

from direct_str_ros.core.tracking_metrics import rms_after
from direct_str_ros.offline.sampled_loop import Scenario, simulate
from direct_str_ros.tools.processes import stop
from direct_str_ros.tools.results import read_csv, write_csv

HOSTS = {'plant_host': '10.231.0.1', 'controller_host': '10.231.0.2'}
VETH = ('dsr_veth_p', 'dsr_veth_c')
PLANT_SIDE = ('reference_generator', 'reference_model', 'plant')


class HostsUnavailable(RuntimeError):
    """Network namespaces cannot be made here (not root, or no ip command)."""


def _ip(*arguments: str) -> None:
    subprocess.run(['ip', *arguments], check=True, capture_output=True, text=True, timeout=30)


def remove_hosts() -> None:
    """Remove the namespaces (and with them the veth pair); quiet if they are not there."""
    for host in HOSTS:
        subprocess.run(['ip', 'netns', 'del', host], capture_output=True, timeout=30)


@contextmanager
def two_hosts(rate_limit: Optional[str] = None) -> Iterator[None]:
    """
    Make the two hosts, joined by a veth pair; remove them afterwards, whatever happens.

    :param rate_limit: a ``tc tbf`` rate for both ends of the link (e.g. ``'1mbit'``)
    :raises HostsUnavailable: without root or the ``ip`` command
    """
    if os.geteuid() != 0:
        raise HostsUnavailable('network namespaces need root (run the script with sudo)')
    if shutil.which('ip') is None:
        raise HostsUnavailable("the 'ip' command (iproute2) is not installed")
    remove_hosts()
    try:
        (plant_host, plant_ip), (controller_host, controller_ip) = HOSTS.items()
        for host in HOSTS:
            _ip('netns', 'add', host)
        _ip('link', 'add', VETH[0], 'type', 'veth', 'peer', 'name', VETH[1])
        for (host, address), device in zip(HOSTS.items(), VETH):
            _ip('link', 'set', device, 'netns', host)
            _ip('-n', host, 'addr', 'add', f'{address}/24', 'dev', device)
            _ip('-n', host, 'link', 'set', device, 'up')
            _ip('-n', host, 'link', 'set', 'lo', 'up')
            if rate_limit:
                subprocess.run(['ip', 'netns', 'exec', host, 'tc', 'qdisc', 'add', 'dev', device,
                                'root', 'tbf', 'rate', rate_limit, 'burst', '32kbit',
                                'latency', '50ms'], check=True, capture_output=True, timeout=30)
        yield
    except subprocess.CalledProcessError as error:
        raise HostsUnavailable(f'{" ".join(error.cmd)}: {error.stderr.strip()}') from None
    finally:
        remove_hosts()


def start_on(host: Optional[str], node: str, *ros_args: str, domain: int,
             log: Path) -> subprocess.Popen:
    """
    Start a node executable in a host, discovering only the other host.

    :param host: the namespace (None: this machine, on the loopback)
    :param node: the executable's name (in this Python's bin directory)
    :param ros_args: arguments after ``--ros-args``
    :param domain: the ROS domain id
    :param log: where its output goes
    :return: the process
    """
    environment = ['env', f'ROS_DOMAIN_ID={domain}', 'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST']
    prefix = []
    if host is not None:
        peer = [address for name, address in HOSTS.items() if name != host][0]
        environment.append(f'ROS_STATIC_PEERS={peer}')
        prefix = ['ip', 'netns', 'exec', host]
    command = [*prefix, *environment, str(Path(sys.executable).parent / node), '--ros-args',
               *ros_args]
    return subprocess.Popen(command, stdout=log.open('w'), stderr=subprocess.STDOUT)


def run_lockstep(directory: Path, duration: float, rate: float, domain: int) -> Path:
    """
    Run the study across the hosts in lockstep; return the clock's results.csv.

    :param directory: where results and logs go
    :param duration: simulated seconds
    :param rate: the sample rate, Hz
    :param domain: the ROS domain id
    :return: the CSV the lockstep clock wrote
    :raises RuntimeError: if the clock did not finish
    """
    common = ('-p', 'use_sim_time:=true', '-p', 'lockstep:=true', '-p', f'rate_hz:={rate}')
    results = directory / 'lockstep_results.csv'
    processes = [start_on('plant_host', name, *common, domain=domain,
                          log=directory / f'{name}.lockstep.log') for name in PLANT_SIDE]
    processes.append(start_on('controller_host', 'controller', *common, domain=domain,
                              log=directory / 'controller.lockstep.log'))
    clock = start_on('plant_host', 'lockstep_clock', '-p', f'rate_hz:={rate}',
                     '-p', f'duration:={duration}', '-p', f'results_file:={results}',
                     '-p', 'stall_timeout:=60.0', domain=domain,
                     log=directory / 'lockstep_clock.log')
    try:
        code = clock.wait(timeout=600)
    finally:
        stop(processes + [clock])
    if code != 0:
        raise RuntimeError(f'the lockstep clock exited with {code}: '
                           f"{(directory / 'lockstep_clock.log').read_text()[-2000:]}")
    return results


def run_wall_clock(directory: Path, duration: float, rate: float, domain: int,
                   across: bool = True) -> dict:
    """
    Run the loop across the hosts on wall-clock time; return its RMS and latency.

    :param across: False runs all four nodes on this machine instead (the one-host run)
    :param directory: where the timing logs go
    :param duration: wall seconds to run (after the nodes are up)
    :param rate: the sample rate, Hz
    :param domain: the ROS domain id
    :return: ``{'rms', 'latency_p50_us', 'latency_p99_us', ...}`` from the timing logs
    """
    from direct_str_ros.nodes.tick_log import load
    from direct_str_ros.tools.benchmark_wall import loop_metrics, offsets

    phase = offsets(rate)
    processes = []
    for name in (*PLANT_SIDE, 'controller'):
        host = ('controller_host' if name == 'controller' else 'plant_host') if across \
            else None
        processes.append(start_on(
            host, name, '-p', f'rate_hz:={rate}', '-p', f'tick_offset:={phase[name]}',
            '-p', f'timing_log:={directory / (name + ".npz")}', domain=domain,
            log=directory / f'{name}.wall.log'))
    try:
        time.sleep(3.0 + duration)  # start-up and discovery, then the measured run
        window = (time.monotonic_ns() - round(duration * 1e9), time.monotonic_ns())
    finally:
        stop(processes)
    logs = {name: load(directory / f'{name}.npz') for name in (*PLANT_SIDE, 'controller')}
    metrics = loop_metrics(logs, window, rate)
    plant, model = logs['plant'], logs['reference_model']
    count = min(plant['output'].size, model['output'].size)
    metrics['rms_tracking_error'] = float(
        rms_after(plant['started_ns'][:count] / 1e9,
                  plant['output'][:count] - model['output'][:count], 0.0))
    return metrics


def main() -> int:
    """Run the study across two hosts and report it next to one host."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=10.0,
                        help='simulated seconds of the lockstep run (default 10)')
    parser.add_argument('--wall-duration', type=float, default=5.0,
                        help='measured seconds of the wall-clock run (default 5)')
    parser.add_argument('--rate', type=float, default=500.0, help='Hz (default 500)')
    parser.add_argument('--domain-id', type=int, default=42)
    parser.add_argument('--rate-limit', help="tc tbf rate of the link, e.g. '1mbit'")
    parser.add_argument('--output', type=Path, help='write the report here as JSON too')
    options = parser.parse_args()
    directory = Path(tempfile.mkdtemp(prefix='direct_str_ros_two_hosts_'))
    try:
        with two_hosts(options.rate_limit):
            results = run_lockstep(directory, options.duration, options.rate,
                                   options.domain_id)
            wall = run_wall_clock(directory, options.wall_duration, options.rate,
                                  options.domain_id)
        one_host_wall = run_wall_clock(directory, options.wall_duration, options.rate,
                                       options.domain_id + 1, across=False)
    except HostsUnavailable as error:
        print(f'two_hosts: {error}', file=sys.stderr)
        return 2
    one_host = directory / 'one_host.csv'
    write_csv(one_host, simulate(Scenario(rate_hz=options.rate, duration=options.duration)))
    columns = read_csv(results)
    report = {
        'lockstep_identical_to_one_host': results.read_bytes() == one_host.read_bytes(),
        'lockstep_rms': rms_after(columns['time'], columns['tracking_error'], 0.0),
        'wall_clock_two_hosts': wall,
        'wall_clock_one_host': one_host_wall,
        'logs': str(directory),
    }
    print(json.dumps(report, indent=2))
    if options.output:
        options.output.write_text(json.dumps(report, indent=2) + '\n')
    return 0 if report['lockstep_identical_to_one_host'] else 1


if __name__ == '__main__':
    sys.exit(main())
