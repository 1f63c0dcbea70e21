"""
A ROS domain of a run's own: the first id in 1..101 whose lock file no other run holds.

Two runs in one ROS_DOMAIN_ID see each other's topics: a ``run_scenario`` started beside a
running loop would exchange samples with it. Each run that wants a domain of its own takes
one here and holds an exclusive ``flock`` on its lock file for as long as the process lives
(``scripts/env.sh`` and the tests take theirs the same way, from the same files).
"""

import fcntl
import os
from pathlib import Path
import tempfile
from typing import IO

#: The domain ids tried: Linux allows 0..101 with the default participant ports; 0 is
#: everybody's default and is left alone.
DOMAINS = range(1, 102)

_held: list[tuple[int, IO]] = []


class NoFreeDomain(RuntimeError):
    """Every domain id is held by another run."""


def lock_path(domain: int) -> Path:
    """
    Return the lock file of a domain id.

    :param domain: the id
    :return: the file's path
    """
    return Path(os.environ.get('TMPDIR', tempfile.gettempdir())) / \
        f'direct_str_ros_domain_{domain}.lock'


def take_free_domain() -> int:
    """
    Take the first domain id no other run holds, and hold it until the process exits.

    Never the domain of the environment's ``ROS_DOMAIN_ID`` (where other things run); asked
    again, the process gets a domain it already holds.

    :return: the id
    :raises NoFreeDomain: if every id is held
    """
    current = os.environ.get('ROS_DOMAIN_ID', '')
    for domain, _ in _held:
        if str(domain) != current:
            return domain
    for domain in DOMAINS:
        if str(domain) == current:
            continue
        handle = open(lock_path(domain), 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held.append((domain, handle))
        return domain
    raise NoFreeDomain(f'every ROS domain id {DOMAINS.start}..{DOMAINS.stop - 1} is held by '
                       'another run')
