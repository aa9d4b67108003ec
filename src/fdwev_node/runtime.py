"""Running the project's nodes: one ``main`` for all of them, and the executor they spin in.

The executor is rclpy's C++ ``EventsExecutor`` (``rclpy.experimental``): the Python
SingleThreadedExecutor rebuilds its wait set on every spin, which cost most of a lockstep
step's wall time. ``FDWEV_EXECUTOR=single`` selects the classic executor, e.g. to rule the
experimental one out when debugging.
"""

from __future__ import annotations

import gc
import os
import signal
import sys
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from fdwev_common.graph_contract import START_GATE_FD_ENV

#: Exceptions that mean "bad configuration" (parameter, scenario or vehicle file): the node says
#: why and exits with status 2 instead of printing a traceback.
CONFIGURATION_ERRORS: tuple[type[BaseException], ...] = (ValueError, ParameterException)


def make_executor(context: Context | None = None) -> Any:
    """The executor every node of the project spins in (see the module docstring)."""
    if os.environ.get("FDWEV_EXECUTOR", "events") == "single":
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


class StopRequest:
    """SIGINT and SIGTERM ask the spin loop to stop, nothing more.

    rclpy's own handlers shut the context down at once, from their signal thread: a callback
    running at that moment failed in its next publish (``publisher's context is invalid``), which
    the executor logged as ``[FATAL] Exception in '...' callback`` with a traceback. With this
    flag the loop ends between callbacks; the node is destroyed before the context is shut down,
    and a bag operation or a second signal is never interrupted by an exception.
    """

    def __init__(self) -> None:
        self.requested = False
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._on_signal)

    def _on_signal(self, _signum: int, _frame: Any) -> None:
        self.requested = True


def wait_for_start_gate() -> bool:
    """Wait at the launcher's start gate, if this process has one: the launcher writes the run's
    ROS domain id and a newline once its checks have passed (the node joins that domain), or
    closes the gate when it refuses the run (False: the process ends without a node). True
    without a gate."""
    fd_text = os.environ.pop(START_GATE_FD_ENV, None)
    if fd_text is None:
        return True
    fd = int(fd_text)
    message = b""
    try:
        while not message.endswith(b"\n") and (chunk := os.read(fd, 16)):
            message += chunk
    finally:
        os.close(fd)
    if not message.endswith(b"\n"):
        return False
    os.environ["ROS_DOMAIN_ID"] = message.decode().strip()
    return True


def run_node(
    node_factory: Callable[[], Node],
    args: list[str] | None = None,
    *,
    label: str,
    on_close: Callable[[Node], None] | None = None,
    more_configuration_errors: tuple[type[BaseException], ...] = (),
) -> int:
    """Init rclpy, build the node, spin it until Ctrl-C/SIGTERM/shutdown, clean up.

    Returns the process exit status: 0 after a normal stop (SIGINT or SIGTERM, see
    :class:`StopRequest`: the loop ends within one ``spin_once`` timeout), 2 on a configuration
    error (printed with ``label``). ``on_close`` runs before the node is destroyed (e.g. to close
    a bag). A process started behind a start gate (:func:`wait_for_start_gate`) whose
    launcher refused the run returns 0 without a node.
    """
    try:
        if not wait_for_start_gate():
            return 0
    except KeyboardInterrupt:  # the launcher stopped before it opened the gate
        return 0
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node: Node | None = None
    executor = None
    status = 0
    try:
        node = node_factory()
        executor = make_executor()
        executor.add_node(node)
        stop = StopRequest()  # a Ctrl-C before, while the node is built, is a KeyboardInterrupt
        # spin_once in a loop, not spin(): EventsExecutor.spin() of rclpy 7.1.6 never dispatches
        # (seen here: no timer fired and SIGINT did not end it); spin_once does both.
        while rclpy.ok() and not stop.requested:
            executor.spin_once(timeout_sec=0.25)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (*CONFIGURATION_ERRORS, *more_configuration_errors) as exc:
        print(f"{label}: {exc}", file=sys.stderr, flush=True)
        status = 2
    finally:
        if node is not None:
            if on_close is not None:
                on_close(node)
            node.destroy_node()
        else:
            # A node that failed in its constructor is left in a reference cycle: collected now,
            # its entry in the ROS graph goes with it (a forked node process ends without the
            # interpreter's finalization, and others' graphs would list it until its lease ends).
            gc.collect()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
    return status
