"""
The QoS profiles of the data topics: what each mode needs, and no more.

Lockstep (``LOCKSTEP_QOS``, every endpoint): reliable, keep last 10, transient local. The
protocol counts every sample, so none may be lost; a node that matches its peer late
(discovery is asynchronous) still gets the samples it missed. Best effort is not an option
there: a lost sample would stall the run until the clock's retry.

Wall clock: publishers are reliable and volatile (``WALL_PUBLISHER_QOS``, rclpy's default
profile, depth 10); subscriptions are best effort and volatile (``WALL_SUBSCRIPTION_QOS``),
the most permissive request, so that any publisher matches: one made with default QoS, a
best-effort sensor driver, ``ros2 topic pub``, or a lockstep node. A control loop on wall-clock
time uses the latest sample, so a late one is worth nothing and a lost one is replaced a
period later. ``ros2 topic echo`` and ``ros2 topic hz`` adapt to either automatically.

Every data endpoint accepts rclpy's standard QoS overrides
(``qos_overrides./<topic>.<publisher|subscription>.<policy>`` parameters, e.g. in a
parameter file), see :data:`OVERRIDES`.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.qos_overriding_options import QoSOverridingOptions

LOCKSTEP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: The profile of the lockstep protocol, also what tests publish with (it matches both modes).
DATA_QOS = LOCKSTEP_QOS
WALL_PUBLISHER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
WALL_SUBSCRIPTION_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
#: The overridable policies of every data endpoint (history, depth, reliability, durability).
OVERRIDES = QoSOverridingOptions.with_default_policies()


def data_qos(lockstep: bool, publisher: bool) -> QoSProfile:
    """
    Return the profile of a data endpoint.

    :param lockstep: the node runs in lockstep
    :param publisher: the endpoint is a publisher (else a subscription)
    :return: the profile
    """
    if lockstep:
        return LOCKSTEP_QOS
    return WALL_PUBLISHER_QOS if publisher else WALL_SUBSCRIPTION_QOS
