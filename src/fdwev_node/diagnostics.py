"""Statuses on ``/diagnostics``: one-status messages, and a node's input health."""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue


def diagnostic(
    stamp: Any, name: str, hardware_id: str, level: int, message: str, values: dict[str, str]
) -> DiagnosticArray:
    """A DiagnosticArray stamped ``stamp`` holding one status."""
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    array = DiagnosticArray()
    array.header.stamp = stamp
    array.status = [status]
    return array


class InputFaultReporter:
    """A node's input health on /diagnostics: ERROR on every bad sample (logged at most once a
    second), one OK when good input returns, nothing while all is well."""

    def __init__(self, node: Any, publisher: Any, name: str, consequence: str) -> None:
        self._node = node
        self._publisher = publisher
        self._name = name
        #: What the bad input costs, e.g. "no command".
        self._consequence = consequence
        self.fault: str | None = None

    def publishes(self, fault: str | None) -> bool:
        """Whether :meth:`report` of ``fault`` publishes: a fault does, and the first report of no
        fault after one; no fault while all is well (every step) does not, so a caller need not
        build the stamp and values then."""
        return fault is not None or self.fault is not None

    def report(self, stamp: Any, fault: str | None, values: dict[str, str] | None = None) -> None:
        if not self.publishes(fault):
            return
        self.fault = fault
        level = DiagnosticStatus.ERROR if fault else DiagnosticStatus.OK
        text = f"{self._consequence}: {fault}" if fault else "input good again"
        if fault:
            self._node.get_logger().error(text, throttle_duration_sec=1.0)
        self._publisher.publish(
            diagnostic(stamp, self._name, self._node.get_name(), level, text, values or {})
        )
