"""Start-up, spin and shutdown of every TS-LA node: :func:`run_node`."""

from __future__ import annotations

import contextlib
import faulthandler
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from types import FrameType
from typing import TypeVar

import rclpy
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from tsla_msgs_py.errors import NodeConfigError
from tsla_msgs_py.signals import STACKS_SIGNAL, STOP_SIGNALS

__all__ = ["NodeConfigError", "run_node", "run_nodes", "short_lived_participant", "spin",
           "spin_all"]

N = TypeVar("N", bound=Node)
"""The node class :func:`run_node` builds and hands its body."""

Body = Callable[[N, threading.Event], None]
"""What runs the node once it is built: ``body(node, stop)`` returns when it is done or
soon after ``stop`` is set (SIGINT/SIGTERM)."""
ManyBody = Callable[[list[Node], threading.Event], None]
""":func:`run_nodes`' body: ``body(nodes, stop)``."""


COMMAND_LINE: list[str] = []
"""The command line :func:`run_node` gave ``rclpy.init`` (``SpecNode`` refuses ``-p`` names
its node does not have; names from a ``--params-file`` only get a warning)."""

TRANSPORTS_ENV = "FASTDDS_BUILTIN_TRANSPORTS"
PROFILES_ENV = "FASTRTPS_DEFAULT_PROFILES_FILE"
RANGE_ENV = "ROS_AUTOMATIC_DISCOVERY_RANGE"
SHORT_LIVED_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>tsla_short_lived_udp</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>32</maxInitialPeersRange>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="tsla_short_lived" is_default_profile="true">
      <rtps>
        <builtin>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <userTransports><transport_id>tsla_short_lived_udp</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
"""
"""A short-lived tool's participant with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: UDP on
127.0.0.1 only (what that range means), no shared memory, and the unicast peers of 32
participants (as rmw_fastrtps gives a LOCALHOST participant), so it finds every node."""


def _profile_file() -> str:
    import tempfile

    path = os.path.join(tempfile.gettempdir(), f"tsla_short_lived_{os.getuid()}.xml")
    try:
        with open(path, encoding="utf-8") as f:
            if f.read() == SHORT_LIVED_PROFILE:
                return path
    except OSError:
        pass
    tmp = f"{path}.{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(SHORT_LIVED_PROFILE)
    os.replace(tmp, path)  # atomic: a concurrent tool reads the old file or the new one
    return path


@contextlib.contextmanager
def short_lived_participant() -> Iterator[None]:
    """Create the DDS participant of a short-lived tool in here: on UDP, no shared memory.

    Why: a participant that joins and leaves a running graph over Fast DDS's shared-memory
    transport (every ``tsla disturb``, ``tsla switch``, ``tsla status``) stalled a live
    1 kHz plant's ``publish`` for 333 ms at a time, in 7 of 48 knocks (the
    bench's 60 s runs knock with ``tsla disturb``): ticks skipped, a watchdog trip. With
    the tool's participant on UDP the same knocks stalled nothing (an A/B of the
    two transports, on the ``make bench`` machine). The loop's own nodes keep shared memory.

    How, since rmw_fastrtps and Fast DDS read the environment when the participant is
    made (``rclpy.init`` and the first node: both go in here):

    - with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (``make`` sets it) rmw_fastrtps
      picks the transports itself, shared memory included, so the range is set to
      ``SYSTEM_DEFAULT`` and :data:`SHORT_LIVED_PROFILE` (localhost UDP) is the default
      profile. Fast DDS loads that file once per process, at its first participant: this
      holds for a tool's own process (the CLI), not for a second participant of a
      process that already has one;
    - otherwise (the default range, the subnet) only ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``.

    Variables the user set are left alone, and everything is restored on the way out. In a
    process whose default rclpy context is up (it has a participant already, and Fast DDS
    has loaded its profiles) nothing is changed.
    """
    if rclpy.ok():
        yield
        return
    saved = {k: os.environ.get(k) for k in (TRANSPORTS_ENV, PROFILES_ENV, RANGE_ENV)}
    if os.environ.get(RANGE_ENV, "").upper() == "LOCALHOST":
        if PROFILES_ENV not in os.environ:
            os.environ[PROFILES_ENV] = _profile_file()
            os.environ[RANGE_ENV] = "SYSTEM_DEFAULT"
    else:
        os.environ.setdefault(TRANSPORTS_ENV, "UDPv4")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


EXECUTORS = ("events", "single")
"""``TSLA_EXECUTOR`` values: rclpy's C++ ``EventsExecutor`` (default) or the Python
``SingleThreadedExecutor``."""


def make_executor(threads: int = 1, kind: str | None = None) -> Executor:
    """The executor of a node process.

    Default: rclpy's ``EventsExecutor`` (C++ event queue: no Python wait-set rebuild per
    callback, about a quarter of the CPU of the ``SingleThreadedExecutor`` here and half
    the latency per hop). It is driven with ``spin_once`` in a loop: its ``spin()``
    delivers nothing in these wheels, and it supports only one-argument subscription
    callbacks (no message info). ``TSLA_EXECUTOR=single`` selects the Python executor
    (for comparisons); ``threads > 1`` a ``MultiThreadedExecutor``.
    """
    if threads > 1:
        return MultiThreadedExecutor(num_threads=threads)
    kind = kind or os.environ.get("TSLA_EXECUTOR", "events")
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind != "single":
        raise NodeConfigError(f"TSLA_EXECUTOR={kind!r} is invalid: use one of {EXECUTORS}")
    return SingleThreadedExecutor()


def spin(node: Node, stop: threading.Event, threads: int = 1) -> None:
    """The default body: spin ``node`` until ``stop`` is set (checked every 0.1 s)."""
    spin_all([node], stop, threads)


def spin_all(nodes: Sequence[Node], stop: threading.Event, threads: int = 1) -> None:
    """Spin ``nodes`` under one executor until ``stop`` is set (checked every 0.1 s): the
    body of a composed process (:func:`run_nodes`)."""
    executor = make_executor(threads)
    for node in nodes:
        executor.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        for node in nodes:
            executor.remove_node(node)


def _one_line(exc: BaseException) -> str:
    return "; ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def run_node(factory: Callable[[], N], args: Sequence[str] | None = None,
             threads: int = 1, body: Body[N] | None = None) -> int:
    """Init rclpy, build the node, run ``body`` until SIGINT/SIGTERM, shut down; exit code.

    rclpy's own signal handlers are not installed: SIGINT and SIGTERM set an event that
    the body checks (the default body, :func:`spin`, at least every 0.1 s), so the node
    always leaves the executor before anything is torn down; then ``node.close()`` (if it
    has one) and ``destroy_node``; exit code 0. The first signal is logged, one line per
    node, naming it (:func:`stop_line`). A configuration error at start-up (an
    invalid parameter, an unparsable ``-p``) is printed as one line, exit code 2, without
    a traceback. While it runs, SIGUSR1 prints every thread's stack to stderr
    (:data:`STACKS_SIGNAL`).

    Parameters
    ----------
    factory : callable
        Builds the node (after ``rclpy.init``).
    args : sequence of str, optional
        Command line for ``rclpy.init`` (default ``sys.argv``; ``[]`` for none).
    threads : int
        Executor threads of the default body.
    body : callable, optional
        ``body(node, stop)``; default :func:`spin`. The recorder drains its queues after
        ``stop``; the replay plays the bag and returns when done.
    """
    built: list[N] = []  # the node as its own class, for the body

    def build() -> N:
        built.append(factory())
        return built[0]

    def one(_nodes: list[Node], stop: threading.Event) -> None:
        if body is None:
            spin(built[0], stop, threads)
        else:
            body(built[0], stop)

    return run_nodes([build], one, args)


STOP_LINE_WAIT_S = 5.0
"""How long a node's end waits for the relay's thread to have logged its stop line [s]."""


def _ignore(_signum: int, _frame: FrameType | None) -> None:
    """The Python-level handler of a stop signal: nothing (see :class:`SignalRelay`)."""


class SignalRelay:
    """SIGINT and SIGTERM set ``stop`` and log the node's one stop line, from a thread of
    their own.

    A Python signal handler runs in the main thread, between two bytecodes of whatever it
    was doing. There, ``stop.set()`` deadlocks if the main thread was inside ``stop.wait()``
    (both take the event's lock, which is not reentrant), and a log line can meet the
    logger's lock: a recorder stopped that way hung in its handler until it was killed.
    So the handler does nothing; the interpreter's C-level handler writes the signal's
    number to a pipe (``signal.set_wakeup_fd``), and this relay's thread reads it and acts.
    It is made and closed in the main thread.
    """

    def __init__(self, stop: threading.Event, nodes: Sequence[Node]) -> None:
        self._stop, self._nodes = stop, nodes
        self._read, self._write = os.pipe()
        os.set_blocking(self._write, False)
        self._previous_fd = signal.set_wakeup_fd(self._write, warn_on_full_buffer=False)
        self._previous = {sig: signal.signal(sig, _ignore) for sig in STOP_SIGNALS}
        self._thread = threading.Thread(target=self._relay, name="tsla-stop-signals",
                                        daemon=True)
        self._thread.start()

    def _relay(self) -> None:
        while True:
            try:
                data = os.read(self._read, 16)
            except OSError:
                return
            if not data:  # closed
                return
            for signum in data:
                if signum in STOP_SIGNALS:
                    first = not self._stop.is_set()
                    self._stop.set()  # first: the line may wait for the logger
                    if first:
                        log_stop_signal(self._nodes, signum)

    def close(self) -> None:
        """Give the signals back their previous handlers and end the thread."""
        signal.set_wakeup_fd(self._previous_fd)
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        os.close(self._write)  # the thread reads end-of-file and returns
        self._thread.join(timeout=STOP_LINE_WAIT_S)  # its stop line out first
        os.close(self._read)


def _register_stacks() -> bool:
    """Print every thread's stack on :data:`STACKS_SIGNAL`; False where stderr is no file
    (a test capturing it in memory) or the signal cannot be handled here."""
    try:
        faulthandler.register(STACKS_SIGNAL, file=sys.stderr, all_threads=True)
    except (OSError, ValueError, AttributeError, RuntimeError):
        return False
    return True


SIGNAL_REASONS = {signal.SIGINT: "Ctrl-C or an interrupt",
                  signal.SIGTERM: "a stop request: the launcher, kill or a service manager"}
"""Why a node usually gets each signal it stops on (the one line it logs says it)."""


def stop_line(signum: int) -> str:
    """The line a node logs when it stops on signal ``signum``."""
    name = signal.Signals(signum).name
    why = SIGNAL_REASONS.get(signal.Signals(signum), "a signal")
    return f"stopping: {name} received ({why}); shutting down cleanly"


def log_stop_signal(nodes: Sequence[Node], signum: int) -> None:
    """One line per node (through its logger) that it stops on ``signum``; to stderr when
    no node is built yet."""
    line = stop_line(signum)
    if not nodes:
        print(f"[INFO] {line}", file=sys.stderr, flush=True)
    for node in nodes:
        try:
            node.get_logger().info(line)
        except Exception:  # a logger that is gone must not turn the stop into a crash
            print(f"[INFO] [{getattr(node, 'get_name', lambda: '?')()}]: {line}",
                  file=sys.stderr, flush=True)


def run_nodes(factories: Sequence[Callable[[], Node]], body: ManyBody,
              args: Sequence[str] | None = None) -> int:
    """:func:`run_node` for several nodes in one process (composition): build them in
    order, run ``body(nodes, stop)`` until SIGINT/SIGTERM, then close and destroy them in
    the reverse order. A configuration error of any node stops the start-up (exit code 2,
    one line naming it) and destroys the nodes already built."""
    COMMAND_LINE[:] = list(args) if args is not None else list(sys.argv)
    try:
        rclpy.init(args=list(COMMAND_LINE), signal_handler_options=SignalHandlerOptions.NO)
    except RuntimeError as exc:  # rcl's RCLError: e.g. "-p q:=[1, 2.5]" (mixed list)
        print(f"[FATAL] refusing to start: {_one_line(exc)}", file=sys.stderr, flush=True)
        return 2
    stop = threading.Event()
    nodes: list[Node] = []
    relay = SignalRelay(stop, nodes)
    # SIGUSR1 prints every thread's stack to stderr (the node's log), from C: it works while
    # a thread is stuck in rcl or DDS. The launcher sends it to a node that overran its stop
    # budget, just before it kills it, so that the log says where the node was stuck.
    stacks = _register_stacks()
    try:
        try:
            for factory in factories:
                nodes.append(factory())
        except (NodeConfigError, InvalidParameterValueException, ValueError) as exc:
            print(f"[FATAL] refusing to start: {_one_line(exc)}", file=sys.stderr, flush=True)
            return 2
        body(nodes, stop)
    finally:
        for node in reversed(nodes):
            closer = getattr(node, "close", None)
            if callable(closer):
                closer()
            node.destroy_node()
        rclpy.try_shutdown()
        relay.close()
        if stacks:
            faulthandler.unregister(STACKS_SIGNAL)
    return 0
