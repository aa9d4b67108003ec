"""One process that imports the graph's node modules once and forks each node process from them.

A graph of one process per node used to start six Pythons, and each imported rclpy, numpy, the
message packages and its own cores (NumPy, SciPy, numba, OSQP) by itself: about half of the CPU
time before the first step, on a machine that has two cores. The launcher
(:class:`fdwev_tools.launch.Supervisor`) now starts this server at once; it imports the run's node
modules once and forks one child per node from them. A child is a process of its own, as before: its
own session and process group, its own log file, its own ROS context and DDS participant, its own
start gate; it runs its module's ``main`` with the command line a ``python -m MODULE`` process
would have had. Only the imports are shared (copy-on-write pages), and nothing is created before
the fork that a child could share with another: no thread, no ROS context.

A node process is forked as soon as its own module is imported (with the modules imported
before it), not after every module: once its start gate is open it makes its ROS context and
node while the server imports the next module (the launcher asks for the nodes in the order of
``fdwev_tools.launch.FORK_ORDER``), so on a machine of several cores the first step no longer
waits for every import and then for every node. While no request waits, the server imports the
modules it was started with ahead. SIGCHLD is held back during an import (a child that ends
then is reported after it), so no system call of an import is interrupted.

The server is the children's parent, so it reaps them and reports each one's exit status to the
launcher, which sees them through :class:`ForkedProcess`, the part of ``subprocess.Popen`` that it
uses. A child gets SIGTERM when the server dies, and the server when the launcher dies, so a
killed launcher still leaves no node behind.

Protocol, on a SOCK_SEQPACKET socket pair: the launcher sends one JSON request per node
(``name``, ``module``, ``argv``) with two file descriptors, its log file and its start gate's
read end; the server answers ``{"name", "pid", "forked_at"}`` once forked (``forked_at`` its
``time.monotonic()``) and ``{"pid", "exit"}`` once reaped
(``exit`` as ``Popen.returncode``: negative for a signal). The launcher closing its end ends the
requests; the server exits once every child has ended.
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib
import inspect
import json
import os
import select
import signal
import socket
import subprocess
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from fdwev_common.graph_contract import START_GATE_FD_ENV

#: Names the file descriptor of the server's end of the socket pair.
SERVER_FD_ENV = "FDWEV_FORK_SERVER_FD"
#: Largest request or answer [bytes] (a request carries a node's command line).
MESSAGE_BYTES = 65536
#: How long the launcher waits for the server to end once it should (its children ended, or
#: killed) [s], and how often it looks at a node process that the server can no longer report.
SERVER_EXIT_S = 2.0
ORPHAN_POLL_S = 0.05
#: prctl(2) options: the thread's command name (``ps -o comm``, ``top``), the parent-death signal.
PR_SET_NAME = 15
PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class ForkRequest:
    """What one node process is: its name, module, command line and the descriptors it gets."""

    name: str
    module: str
    argv: list[str]
    log_fd: int
    gate_fd: int


def _prctl(option: int, value: int | bytes) -> None:
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(option, value)


def die_with_parent(parent_pid: int) -> None:
    """In a child, before it runs anything: SIGTERM when its parent dies, even by SIGKILL (Linux),
    so a killed launcher leaves no node behind. A parent that died between the fork and the prctl
    would never send it: the child then ends at once."""
    _prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent_pid:
        os._exit(1)


def _flush_output() -> None:
    """Flush Python's and C's standard output buffers."""
    sys.stdout.flush()
    sys.stderr.flush()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


def _send(sock: socket.socket, message: dict) -> None:
    with contextlib.suppress(OSError):  # the launcher is gone: its children end with it
        sock.send(json.dumps(message).encode())


def _reap(sock: socket.socket, children: set[int]) -> None:
    """Report every child that has ended, without waiting for the others."""
    while children:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            children.clear()
            return
        if pid == 0:
            return
        children.discard(pid)
        _send(sock, {"pid": pid, "exit": os.waitstatus_to_exitcode(status)})


def _import_for_forks(module: str) -> None:
    """Import ``module`` here, so that the children forked from now on share it; a module that
    fails to import fails again in its child, into the node's own log."""
    if module not in sys.modules:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGCHLD})
        try:
            with contextlib.suppress(Exception):
                importlib.import_module(module)
            _prepare_shared_state()
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGCHLD})


def serve(sock: socket.socket, ahead: Sequence[str] = ()) -> ForkRequest | None:
    """Fork a child per request, once its module is imported, until the launcher closes its end;
    then reap the children. While no request waits, import the modules of ``ahead``.

    Returns None in the server once every child has ended, and the child's request in a child:
    the fork returns from here, so that the child unwinds the server's frames before its node
    runs."""
    wake_read, wake_write = os.pipe()
    os.set_blocking(wake_write, False)
    signal.signal(signal.SIGCHLD, lambda _signum, _frame: None)
    signal.set_wakeup_fd(wake_write)
    children: set[int] = set()
    requests_open = True
    ahead = [module for module in ahead if module not in sys.modules]
    while requests_open or children:
        timeout = 0.0 if requests_open and ahead else None
        ready, _, _ = select.select([sock, wake_read] if requests_open else [wake_read], [], [], timeout)
        if not ready and ahead:
            _import_for_forks(ahead.pop(0))
            continue
        if wake_read in ready:
            with contextlib.suppress(BlockingIOError):
                os.read(wake_read, 512)
        _reap(sock, children)
        if not requests_open or sock not in ready:
            continue
        try:
            data, fds, _, _ = socket.recv_fds(sock, MESSAGE_BYTES, 2)
        except ConnectionResetError:
            data, fds = b"", []
        if not data:
            requests_open = False
            continue
        fields = json.loads(data)
        request = ForkRequest(fields["name"], fields["module"], fields["argv"], fds[0], fds[1])
        _import_for_forks(request.module)
        _flush_output()  # else what the server holds buffered would be written by every child too
        with warnings.catch_warnings():
            # Python 3.12+ warns of any thread at a fork. The server's are OpenBLAS's pools (its
            # fork handler stops them around the fork; the child starts its own) and LTTng-UST's
            # listeners of the ROS libraries (a child has none: it is not traced).
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:
            signal.set_wakeup_fd(-1)
            signal.signal(signal.SIGCHLD, signal.SIG_DFL)
            for fd in (wake_read, wake_write):
                os.close(fd)
            return request
        children.add(pid)
        for fd in fds:
            os.close(fd)
        _send(sock, {"name": request.name, "pid": pid, "forked_at": time.monotonic()})
    return None


def run_child(request: ForkRequest, server_pid: int, sock: socket.socket) -> int:
    """In a forked child: become the node process ``python -m MODULE ARGV`` would have been."""
    sock.close()
    die_with_parent(server_pid)
    os.setsid()
    _prctl(PR_SET_NAME, f"fdwev-{request.name}"[:15].encode())
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    for target in (1, 2):
        os.dup2(request.log_fd, target)
    os.close(request.log_fd)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    os.environ[START_GATE_FD_ENV] = str(request.gate_fd)
    sys.argv = [request.module, *request.argv]
    try:
        module = importlib.import_module(request.module)
        status = module.main()
    except SystemExit as exc:
        status = exc.code
    except KeyboardInterrupt:  # as Python ends on one: the traceback, then death by SIGINT
        traceback.print_exc()
        _flush_output()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
        return 1
    except BaseException:  # as an uncaught exception ends ``python -m``: the traceback, status 1
        traceback.print_exc()
        return 1
    if status is None or isinstance(status, int):
        return status or 0
    print(status, file=sys.stderr)
    return 1


def _prepare_shared_state() -> None:
    """Do before the forks what every child would otherwise do by itself at its start (after
    each new module; what was done already costs nothing again):

    - numba's CPU target loads its typing and lowering registries at the first compiled function
      a process loads (the sim's plant, the tracker's MPC);
    - rclpy's logger finds its caller with ``inspect``, whose first look maps every loaded
      module to its file (the first log line of every node)."""
    if "numba" in sys.modules:
        from numba.core.registry import cpu_target

        cpu_target.target_context.refresh()
    inspect.getframeinfo(sys._getframe())


def main() -> int:
    """``python -m fdwev_tools.fork_server MODULE...``: serve, importing the modules as the
    requests need them or ahead while none waits."""
    sock = socket.socket(fileno=int(os.environ.pop(SERVER_FD_ENV)))
    server_pid = os.getpid()
    _prepare_shared_state()
    request = serve(sock, sys.argv[1:])
    if request is None:
        return 0
    status = run_child(request, server_pid, sock)
    # As multiprocessing's forked children end: without the interpreter's finalization, which
    # would tear down every module inherited from the server (numba's and SciPy's too) and write
    # to each of their pages; the node has shut down and closed everything in its own main.
    _flush_output()
    os._exit(status)


class ForkServer:
    """The launcher's side: start the server, ask it for node processes, follow their ends."""

    def __init__(self, modules: list[str], log_path: str, env: dict[str, str],
                 preexec_fn: Callable[[], None] | None = None) -> None:
        self._sock, server_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        #: When the server was started (``time.monotonic()``).
        self.started_at = time.monotonic()
        with open(log_path, "wb") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", __name__, *modules], stdout=log, stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL, start_new_session=True,
                env={**env, SERVER_FD_ENV: str(server_end.fileno())},
                pass_fds=(server_end.fileno(),), preexec_fn=preexec_fn,
            )
        server_end.close()
        self._pids: dict[str, int] = {}
        #: When the server forked each node (``time.monotonic()``, one clock for the host's
        #: processes): once it had imported that node's module.
        self.forked_at: dict[str, float] = {}
        self._exits: dict[int, int] = {}
        self._closed = False

    def fork(self, name: str, module: str, argv: list[str], log_fd: int, gate_fd: int) -> ForkedProcess:
        """Ask for one node process; the caller keeps (and closes) its descriptors."""
        message = json.dumps({"name": name, "module": module, "argv": argv}).encode()
        socket.send_fds(self._sock, [message], [log_fd, gate_fd])
        return ForkedProcess(self, name, argv)

    def end_requests(self) -> None:
        """No more nodes: the server ends once its children have."""
        if not self._closed:
            self._closed = True
            with contextlib.suppress(OSError):
                self._sock.shutdown(socket.SHUT_WR)

    def read(self, timeout_s: float | None) -> bool:
        """Take the server's answers that arrive within ``timeout_s`` (None: until one comes);
        False once the server is gone."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if self._sock.fileno() < 0:  # closed by close()
                return False
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([self._sock], [], [], wait)
            if not ready:
                return True
            try:
                data = self._sock.recv(MESSAGE_BYTES)
            except OSError:
                data = b""
            if not data:
                return False
            answer = json.loads(data)
            if "exit" in answer:
                self._exits[answer["pid"]] = answer["exit"]
            else:
                self._pids[answer["name"]] = answer["pid"]
                self.forked_at[answer["name"]] = answer["forked_at"]
            deadline = time.monotonic()  # take what is there, wait no more

    def reported(self, name: str) -> bool:
        """Whether the server has reported node ``name``'s end."""
        return self._reported_exit(name) is not None

    def pid_of(self, name: str, timeout_s: float) -> int | None:
        """The pid of node ``name`` once the server has reported its fork (within ``timeout_s``)."""
        deadline = time.monotonic() + timeout_s
        while name not in self._pids:
            if not self.read(max(0.0, deadline - time.monotonic())) or time.monotonic() >= deadline:
                break
        return self._pids.get(name)

    def exit_of(self, name: str, timeout_s: float | None) -> int | None:
        """Node ``name``'s exit status once it has ended (within ``timeout_s``; None: no limit),
        else None. A node the server can no longer report (it is gone) has the server's status
        once the node has ended too (by its parent-death signal)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if (code := self._reported_exit(name)) is not None:
                return code
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not self.read(wait):
                # The last read may have taken the node's report together with the server's end.
                if (code := self._reported_exit(name)) is not None:
                    return code
                pid = self._pids.get(name)
                if pid is None or not _running(pid):
                    return self._server_status()
                if deadline is not None and time.monotonic() >= deadline:
                    return None
                time.sleep(ORPHAN_POLL_S if wait is None else min(ORPHAN_POLL_S, wait))
            elif deadline is not None and time.monotonic() >= deadline:
                return None

    def _reported_exit(self, name: str) -> int | None:
        pid = self._pids.get(name)
        return self._exits.get(pid) if pid is not None else None

    def _server_status(self) -> int:
        """The ended server's exit status (its socket closes as it exits)."""
        with contextlib.suppress(subprocess.TimeoutExpired):
            return self.process.wait(timeout=SERVER_EXIT_S)
        return -signal.SIGKILL

    def kill(self) -> None:
        """End the server at once, and wait (up to SERVER_EXIT_S in all) for its last answers and
        for the children it had forked, which end by their parent-death signal; then close."""
        if self.process.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.process.pid, signal.SIGKILL)
        self._server_status()
        deadline = time.monotonic() + SERVER_EXIT_S
        # The answers it sent before it died, up to the socket's end (bounded: a child that kept
        # the socket open would hold that end back).
        while self.read(max(0.0, deadline - time.monotonic())) and time.monotonic() < deadline:
            pass
        while any(_running(pid) for pid in self._pids.values()) and time.monotonic() < deadline:
            time.sleep(ORPHAN_POLL_S)
        self._sock.close()

    def stop(self, timeout_s: float) -> None:
        """End the requests and wait for the server, which ends once its children have; killed
        (its children with it) if it is still there after ``timeout_s``."""
        self.end_requests()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.process.wait(timeout=timeout_s)
        self.kill()

    def close(self) -> None:
        """Reap the server (ending or ended) and close the socket."""
        self._server_status()
        self._sock.close()


def _running(pid: int) -> bool:
    """Whether process ``pid`` still runs (not gone, not a zombie)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


class ForkedProcess:
    """A node process forked by the server: the part of ``subprocess.Popen`` the launcher uses."""

    def __init__(self, server: ForkServer, name: str, argv: list[str]) -> None:
        self._server = server
        self.name = name
        self.args = argv
        self.returncode: int | None = None

    @property
    def pid(self) -> int:
        """The node's pid (waits for the fork; raises ProcessLookupError if it never came)."""
        pid = self._server.pid_of(self.name, timeout_s=60.0)
        if pid is None:
            raise ProcessLookupError(f"the fork server started no process for {self.name}")
        return pid

    @property
    def reported(self) -> bool:
        """Whether the server has reported this process's end."""
        return self._server.reported(self.name)

    def known_pid(self) -> int | None:
        """The node's pid if the server has reported it by now, else None (no wait)."""
        return self._server.pid_of(self.name, timeout_s=0.0)

    def poll(self) -> int | None:
        """The exit status if the process has ended, else None (no wait)."""
        if self.returncode is None:
            self.returncode = self._server.exit_of(self.name, timeout_s=0.0)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        """The exit status once the process has ended; subprocess.TimeoutExpired after ``timeout``."""
        if self.returncode is None:
            self.returncode = self._server.exit_of(self.name, timeout)
        if self.returncode is None:
            raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
        return self.returncode


if __name__ == "__main__":
    sys.exit(main())
