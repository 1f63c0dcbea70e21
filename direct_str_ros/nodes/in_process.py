"""
Nodes of one process that hand one another their samples by calls, not over DDS.

The nodes of a loop that run in one process know every reader of their topics there: each
input of a started node whose topic another of them publishes can then be given its samples
by a call from the publisher
(:meth:`~direct_str_ros.nodes.sampled_node.SampledNode.deliver_locally`,
:meth:`~direct_str_ros.nodes.sampled_node.SampledNode.feed_output`): no
serialization, no DDS, no executor between them, and a topic that then nothing reads over
DDS is serialized only while a subscription from outside matches (``ros2 topic echo``).
``run_scenario`` does it on simulated time, its lockstep clock giving the time by calls too;
:func:`deliver_in_process` does it for nodes on wall-clock time too, and
:func:`compose_in_process` with their timers shared as well (``loop``, the benchmark's
one-process loops, which so run what a ``loop`` process runs).

On wall-clock time an input that triggers its node's ticks (``trigger: input``) keeps its
subscription: its tick then runs in the executor when the sample arrives, not inside the
publisher's tick, whose timer and timing it would otherwise take.
"""

from typing import Any, Callable, Optional, Sequence

from direct_str_ros.nodes.shared_timers import share_timers

#: What guards a sample handed to a reader: ``(receive, what, reader)`` -> the callable the
#: publisher calls; ``what`` names the sample and the reader for an error.
Guard = Callable[[Callable[[Any], None], str, Any], Callable[[Any], None]]


def local_publishers(nodes: Sequence[Any]) -> dict[str, Any]:
    """
    Return the node that publishes each topic of samples of ``nodes``, by topic.

    :param nodes: sampled-data nodes (:class:`~direct_str_ros.nodes.sampled_node.SampledNode`)
    :return: the node by fully qualified topic (started nodes publish)
    """
    return {topic: node for node in nodes for topic in node.published_topics()}


def guard_in_reader(receive: Callable[[Any], None], what: str,
                    reader: Any) -> Callable[[Any], None]:
    """
    Guard a sample handed to a wall-clock reader: what it raises is a failed tick of the reader.

    Without it the error would land in the tick of the node that published the sample (its
    timer callback makes the call) and count as that node's failure.

    :param receive: what the reader takes each sample's message with
    :param what: the sample and the reader, for the error
    :param reader: the reading node (see ``SampledNode.fail_delivery``)
    :return: the guarded callable
    """
    def guarded(message: Any) -> None:
        try:
            receive(message)
        except Exception as error:  # noqa: B902 (the reader's failure, not the publisher's)
            reader.fail_delivery(what, error)
    return guarded


def deliver_in_process(nodes: Sequence[Any], publishers: Optional[dict[str, Any]] = None,
                       guard: Guard = guard_in_reader) -> list[tuple[str, str]]:
    """
    Have each started node take its inputs from their publishers among ``nodes`` by calls.

    An input is delivered by call when a started node of ``nodes`` publishes its topic; its
    subscription is destroyed. Inputs of nodes not started yet (a controller configured
    later) keep theirs, and so does a wall-clock trigger input (see above). Call it once all
    the nodes are made and before they spin; every later sample of a delivered input comes
    from the publisher in this process only.

    :param nodes: sampled-data nodes of this process (namespaced loops may share one call:
        their topics differ)
    :param publishers: :func:`local_publishers` of ``nodes`` (None: computed)
    :param guard: wraps each delivery (default :func:`guard_in_reader`; a lockstep clock
        stops its run instead)
    :return: ``(topic, reader's fully qualified name)`` of every input delivered by call
    """
    publishers = local_publishers(nodes) if publishers is None else publishers
    delivered = []
    for node in nodes:
        if not node.started:  # (it subscribes once it starts: DDS, as from another process)
            continue
        name = node.get_fully_qualified_name()
        for topic in node.read_topics():
            if topic in publishers and topic != node.wall_clock_trigger_topic:
                source = publishers[topic].get_fully_qualified_name()
                publishers[topic].feed_output(topic, guard(
                    node.deliver_locally(topic, source),
                    f"the sample of '{topic}' could not be given to '{name}'", node))
                delivered.append((topic, name))
    return delivered


def compose_in_process(nodes: Sequence[Any]) -> list[tuple[str, str]]:
    """
    Wire wall-clock nodes of one process: samples by call, one timer per grid.

    :func:`deliver_in_process`, then
    :func:`~direct_str_ros.nodes.shared_timers.share_timers` in the nodes' order (the order
    their ticks run at an instant they share). Call it once the nodes are made and before
    they spin.

    :param nodes: sampled-data nodes of this process, in the order their ticks are to run
    :return: what :func:`deliver_in_process` returns
    """
    delivered = deliver_in_process(nodes)
    share_timers(nodes)
    return delivered
