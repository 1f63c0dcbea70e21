"""
Test configuration: DDS on the loopback in a domain of its own; owned resources as fixtures.

Both variables must be set before rclpy creates a context, so they are set here, before any
test module is imported. Subprocesses started by the tests inherit them. Without a
``ROS_DOMAIN_ID`` from outside (``scripts/env.sh`` sets one it holds a lock on), the session
takes a free domain the same way, so that two test runs on one host never share one. The
compiled loop's cache is a directory of the session's own: the tests compile what they test
and leave nothing in the home directory.
"""

import atexit
import os
import shutil
import tempfile

from direct_str_ros.tools.domain import take_free_domain
import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(take_free_domain())
os.environ['DIRECT_STR_ROS_CACHE'] = tempfile.mkdtemp(prefix='direct_str_ros_cache_')
atexit.register(shutil.rmtree, os.environ['DIRECT_STR_ROS_CACHE'], ignore_errors=True)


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
