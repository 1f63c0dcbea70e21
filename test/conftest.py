"""
Test configuration: keep every DDS participant on the loopback, in a domain of its own.

Both variables must be set before rclpy creates a context, so they are set here, before any
test module is imported. Subprocesses started by the tests inherit them.
"""

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# A domain of this test run's own (CI sets one explicitly); 1..100 are valid on Linux.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.pop('ROS_STATIC_PEERS', None)
