"""
The one QoS profile used on every data endpoint (publishers and subscriptions).

- reliable: a control loop must not silently lose samples on loopback, and the lockstep
  protocol counts every sample;
- keep last 10: a consumer never lags a producer by more than two samples in lockstep, and in
  free-running mode each callback only updates the held value, so a short queue suffices;
- transient local: a node that matches its peer late (discovery is asynchronous) still gets
  the samples it missed, so a lockstep run never starts with a lost first sample.

``ros2 topic echo`` and ``ros2 topic hz`` adapt to it automatically. The lighter profiles
(volatile, a shorter queue) were measured and were not faster (docs/benchmark.md), so the
robust one stays. Best effort is not an option: a lost sample stalls a lockstep run until
the clock's retry.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DATA_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
