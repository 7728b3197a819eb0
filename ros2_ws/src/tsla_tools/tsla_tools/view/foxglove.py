"""The Foxglove link without ROS: its parameters, its channels and the WebSocket server.

Foxglove (the app, or its web page) connects to a running graph with no bridge to
install: ``tsla up --foxglove`` starts one more observer node
(:mod:`tsla_tools.nodes.foxglove_node`) that serves the Foxglove WebSocket protocol with
the ``foxglove-sdk`` (subprotocol ``foxglove.sdk.v1``). Each channel carries a topic's
messages as the graph wrote them: CDR bytes (``message_encoding="cdr"``) with the
type's ``ros2msg`` schema text, the same schema a rosbag2 MCAP stores
(:func:`tsla_msgs_py.msgdefs.full_text`), so Foxglove decodes them as it decodes a
ROS 2 bag. The markers are drawn by the link itself (:func:`tsla_tools.view.markers`), so
a 3D panel shows the cart-pole without the view node.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tsla_controllers import registry
from tsla_msgs_py import topics
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType, Range

if TYPE_CHECKING:
    import subprocess

    import foxglove

BOOL, INT, DOUBLE, STRING = ParamType.BOOL, ParamType.INT, ParamType.DOUBLE, ParamType.STRING
FOXGLOVE_NODE = "foxglove"
DEFAULT_PORT = 8765
"""Foxglove's own default port for a WebSocket connection."""
DEFAULT_BIND = "127.0.0.1"
SUBPROTOCOL = "foxglove.sdk.v1"
"""The WebSocket subprotocol the SDK's server speaks (a client must offer it)."""
TYPE_MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"

FOXGLOVE_SPEC = ParamSpec(FOXGLOVE_NODE, (
    Param("port", INT, DEFAULT_PORT, "WebSocket port Foxglove connects to (0: any free "
          "port); the start-up line says which", range=Range(0, 65535), startup_only=True),
    Param("bind", STRING, DEFAULT_BIND, "address the server listens on: 127.0.0.1 is this "
          "machine only; 0.0.0.0 is every interface, with no authentication", required=True,
          startup_only=True, hint="e.g. -p bind:=127.0.0.1 (the default: this machine only)"),
    Param("controllers", ParamType.STRING_ARRAY, registry.NAMES, "controllers whose "
          "commands get a channel (controllers/<name>/cmd_force)", startup_only=True),
    Param("rate", DOUBLE, 50.0, "how often the queued messages are taken and sent, and the "
          "markers drawn", "Hz", range=Range(1.0, 200.0), startup_only=True),
    Param("markers", BOOL, True, "draw the cart-pole on the visualization channel "
          "(visualization_msgs/MarkerArray) from the newest joint_states"),
    Param("frame_id", STRING, "world", "fixed frame of the markers", required=True),
    Param("model.pole_length", DOUBLE, 0.3, "l, hinge to the pendulum's centre of mass "
          "(the drawn rod is 2 l)", "m", range=Range(0.0, None, low_open=True)),
    Param("track_limit", DOUBLE, float("inf"), "stops drawn at +-track_limit; .inf: none",
          "m", range=Range(0.0, None, low_open=True), allow_inf=True),
), package="tsla_tools", executable="foxglove",
    summary="serves the graph's topics to Foxglove over its WebSocket protocol on "
            "127.0.0.1:8765 (joint_states, true_state, commands, diagnostics, markers)")

SPECS: tuple[ParamSpec, ...] = (FOXGLOVE_SPEC,)
"""Every node spec of this module (the README generator reads it)."""


@dataclass(frozen=True)
class ChannelSpec:
    """One channel: the topic (as Foxglove shows it, absolute) and its ROS type."""

    topic: str
    type_name: str
    stamped: bool = True
    """Whether the message starts with a ``std_msgs/Header`` (its stamp is the log time)."""


def channel_specs(controllers: Sequence[str]) -> list[ChannelSpec]:
    """The channels of a graph with these controller nodes: the plant's samples, every
    command (the mux's and each controller's), the disturbance, diagnostics, the active
    controller's name and the markers."""
    return [
        ChannelSpec("/" + topics.JOINT_STATES, topics.TYPE_JOINT_STATE),
        ChannelSpec("/" + topics.TRUE_STATE, topics.TYPE_JOINT_STATE),
        ChannelSpec("/" + topics.CMD_FORCE, topics.TYPE_WRENCH_STAMPED),
        *(ChannelSpec("/" + topics.controller_cmd_topic(c), topics.TYPE_WRENCH_STAMPED)
          for c in controllers),
        ChannelSpec("/" + topics.DISTURBANCE, topics.TYPE_WRENCH_STAMPED),
        ChannelSpec("/" + topics.DIAGNOSTICS, topics.TYPE_DIAGNOSTIC_ARRAY),
        ChannelSpec("/" + topics.CONTROLLERS_ACTIVE, topics.TYPE_STRING, stamped=False),
        ChannelSpec("/" + topics.VISUALIZATION, TYPE_MARKER_ARRAY, stamped=False),
    ]


def header_stamp_ns(data: bytes) -> int:
    """The ``header.stamp`` of CDR bytes of a message that starts with a Header [ns]
    (0 if the bytes are too short): int32 sec and uint32 nanosec after the 4-byte
    encapsulation, little- or big-endian as it says."""
    if len(data) < 12:
        return 0
    little = data[1] == 1
    sec = int.from_bytes(data[4:8], "little" if little else "big", signed=True)
    nsec = int.from_bytes(data[8:12], "little" if little else "big")
    return max(0, sec * 1_000_000_000 + nsec)


class FoxgloveLink:
    """A Foxglove WebSocket server with one ``cdr``/``ros2msg`` channel per
    :class:`ChannelSpec`.

    Parameters
    ----------
    channels : sequence of ChannelSpec
        What to serve.
    bind, port : str, int
        Where to listen (``port`` 0 or busy: a free port; :attr:`port` says which).
    name : str
        The server's name (Foxglove shows it).
    """

    def __init__(self, channels: Sequence[ChannelSpec], bind: str = DEFAULT_BIND,
                 port: int = DEFAULT_PORT, name: str = "tsla") -> None:
        import foxglove

        from tsla_msgs_py.msgdefs import full_text

        self.context = foxglove.Context()
        self.channels: dict[str, foxglove.Channel] = {}
        self.specs = {c.topic: c for c in channels}
        for spec in channels:
            schema = foxglove.Schema(name=spec.type_name, encoding="ros2msg",
                                     data=full_text(spec.type_name).encode())
            self.channels[spec.topic] = foxglove.Channel(
                spec.topic, schema=schema, message_encoding="cdr", context=self.context)
        self.bind, self.requested_port = bind, port
        try:
            self.server = foxglove.start_server(name=name, host=bind, port=port,
                                                context=self.context)
            self.moved = False
        except Exception:  # the SDK raises its own error for a port in use
            if port == 0:
                raise
            self.server = foxglove.start_server(name=name, host=bind, port=0,
                                                context=self.context)
            self.moved = True
        self.sent = dict.fromkeys(self.channels, 0)

    @property
    def port(self) -> int:
        return int(self.server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.bind}:{self.port}"

    def describe(self) -> str:
        """The start-up line: where Foxglove connects, and who can reach it."""
        moved = (f" (port {self.requested_port} was busy)" if self.moved else "")
        who = ("this machine only" if self.bind in ("127.0.0.1", "localhost", "::1")
               else "every interface, no authentication")
        return (f"foxglove: serving {self.url}{moved}, {who}: in Foxglove, Open connection "
                f"> Foxglove WebSocket > {self.url}")

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Send one message's CDR bytes on the channel of ``topic`` (dropped by the SDK
        when no client subscribes to it)."""
        self.channels[topic].log(data, log_time=log_time_ns)
        self.sent[topic] += 1

    def stop(self) -> None:
        self.server.stop()


def spawn(port: int = DEFAULT_PORT, bind: str = DEFAULT_BIND, sim_time: bool = False,
          timeout: float = 30.0) -> tuple[subprocess.Popen[bytes], str]:
    """Start the Foxglove node in its own process (``tsla replay --foxglove``) and wait for
    its start-up line; ``(process, line)``. Raises ``ToolError`` if it exits first."""
    import re
    import subprocess
    import sys
    import tempfile
    import time

    from tsla_tools.errors import ToolError

    log = tempfile.NamedTemporaryFile(prefix="tsla-foxglove-", suffix=".log", delete=False)
    cmd = [sys.executable, "-m", "tsla_tools.nodes.foxglove_node", "--ros-args",
           "-p", f"port:={port}", "-p", f"bind:={bind}",
           "-p", f"use_sim_time:={'true' if sim_time else 'false'}"]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        with open(log.name, errors="replace") as f:
            m = re.search(r"(foxglove: serving .*)", f.read())
        if m:
            return proc, m.group(1)
        time.sleep(0.1)
    proc.kill()
    proc.wait()
    raise ToolError(f"the Foxglove link did not start (exit {proc.returncode}); its log: "
                    f"{log.name}")
