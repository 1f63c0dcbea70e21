"""
Test configuration: DDS on the loopback in a domain of its own; owned resources as fixtures.

Both variables must be set before rclpy creates a context, so they are set here, before any
test module is imported. Subprocesses started by the tests inherit them. Without a
``ROS_DOMAIN_ID`` from outside (``scripts/env.sh`` sets one it holds a lock on), the session
takes a free domain the same way, so that two test runs on one host never share one.
"""

import os

from direct_str_ros.tools.domain import take_free_domain
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(take_free_domain())


@pytest.fixture
def ros():
    """Yield a :class:`helpers.RosSession`; everything it owns is cleaned up afterwards."""
    from helpers import RosSession
    session = RosSession()
    try:
        yield session
    finally:
        session.close()


@pytest.fixture
def processes():
    """Yield a list to put started processes in; each is stopped (or killed) afterwards."""
    from direct_str_ros.tools.processes import stop
    started: list = []
    try:
        yield started
    finally:
        stop(started)
