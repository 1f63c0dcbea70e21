"""
Reports on ``/diagnostics`` in the conventions of ROS's diagnostic_updater.

Each status is named ``<node>: <task>`` (the node's fully qualified name without the leading
slash, so that loops in namespaces stay apart), with the node's fully qualified name as
``hardware_id``. Besides its own task every sampled-data node reports ``<node>: tick rate``, a
frequency check like diagnostic_updater's ``FrequencyStatus``: the ticks per second of node
time over the last report period against ``rate_hz``, OK within :data:`RATE_TOLERANCE`,
WARN outside it, ERROR when no tick ran at all. diagnostic_updater itself is not on PyPI;
this is the small part of it the nodes need.
"""

from dataclasses import dataclass
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR

#: The achieved tick rate may differ from ``rate_hz`` by this fraction before WARN.
RATE_TOLERANCE = 0.1


@dataclass(frozen=True)
class Report:
    """One task's status: level, message and key-values."""

    task: str
    level: int
    message: str
    values: Sequence[tuple[str, str]] = ()


def tick_rate_report(ticks: int, seconds: float, rate_hz: float,
                     tolerance: float = RATE_TOLERANCE) -> Report:
    """
    Check the achieved tick rate of a report period against the nominal rate.

    :param ticks: ticks run in the period
    :param seconds: the period's length in node time, > 0
    :param rate_hz: the nominal rate
    :param tolerance: the accepted relative deviation
    :return: the ``tick rate`` report
    """
    achieved = ticks / seconds if seconds > 0.0 else 0.0
    values = [('rate_hz', f'{rate_hz:g}'), ('achieved_rate_hz', f'{achieved:.3f}'),
              ('tolerance', f'{tolerance:g}')]
    if ticks == 0:
        return Report('tick rate', ERROR, 'no ticks in the last report period', values)
    if achieved < rate_hz * (1.0 - tolerance):
        return Report('tick rate', WARN, f'tick rate too low: {achieved:.1f} Hz of '
                      f'{rate_hz:g} Hz', values)
    if achieved > rate_hz * (1.0 + tolerance):
        return Report('tick rate', WARN, f'tick rate too high: {achieved:.1f} Hz of '
                      f'{rate_hz:g} Hz', values)
    return Report('tick rate', OK, 'desired tick rate met', values)


def worst(causes: Sequence[tuple[int, str]], ok_message: str) -> tuple[int, str]:
    """
    Combine the causes of a report into one level and message.

    :param causes: ``(level, message)`` of every fault present (may be empty)
    :param ok_message: the message when there is none
    :return: the highest level, and the messages of the causes at that level
    """
    if not causes:
        return OK, ok_message
    level = max(level for level, _ in causes)
    return level, '; '.join(message for cause_level, message in causes if cause_level == level)


class Episodes:
    """
    Logs each fault once when it starts and once when it ends, not at every report.

    :param logger: the node's logger
    """

    def __init__(self, logger) -> None:
        self._logger = logger
        self._active: dict[str, str] = {}

    def update(self, causes: dict[str, tuple[int, str]]) -> None:
        """
        Log the faults that began or ended since the last call.

        :param causes: the faults present, by a key that stays the same while it lasts
        """
        for key, (level, message) in causes.items():
            if key in self._active:
                continue
            # One call site per severity: rclpy's logger refuses to change it at a site.
            if level >= ERROR:
                self._logger.error(message)
            elif level >= WARN:
                self._logger.warning(message)
            else:
                self._logger.info(message)
        for key in set(self._active) - set(causes):
            self._logger.info(f'cleared: {self._active[key]}')
        self._active = {key: message for key, (_, message) in causes.items()}


class DiagnosticsPublisher:
    """
    Publishes a node's reports as one ``DiagnosticArray``.

    :param node: the node reporting
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._publisher = node.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.hardware_id = node.get_fully_qualified_name()
        self.prefix = self.hardware_id.lstrip('/')

    def status_name(self, task: str) -> str:
        """
        Return the status name of a task, ``<node>: <task>``.

        :param task: the task
        :return: the name
        """
        return f'{self.prefix}: {task}'

    def message(self, reports: Sequence[Report]) -> DiagnosticArray:
        """
        Build the array of statuses for ``reports``, stamped with the node clock.

        :param reports: the reports
        :return: the message
        """
        array = DiagnosticArray(status=[
            DiagnosticStatus(level=report.level, name=self.status_name(report.task),
                             message=report.message, hardware_id=self.hardware_id,
                             values=[KeyValue(key=k, value=v) for k, v in report.values])
            for report in reports])
        array.header.stamp = self._node.get_clock().now().to_msg()
        return array

    @property
    def publisher(self):
        """Return the rclpy publisher."""
        return self._publisher
