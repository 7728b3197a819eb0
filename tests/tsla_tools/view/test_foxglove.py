"""The Foxglove link: a client speaking the Foxglove WebSocket protocol (the ``websockets``
package, not the SDK) receives the channels of a running ``tsla up --foxglove`` graph and
decodes their samples with the advertised ``ros2msg`` schema (``mcap_ros2``'s decoder,
not ours)."""

from __future__ import annotations

import asyncio
import json
import math
import os
import re
import signal
import struct
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

from tsla_msgs_py.cdr import JointStateEncoder
from tsla_tools.view.foxglove import (
    SUBPROTOCOL,
    FoxgloveLink,
    channel_specs,
    header_stamp_ns,
)

TSLA = Path(__file__).resolve().parents[3] / ".venv" / "bin" / "tsla"


def _decoder(channel: dict[str, Any]) -> Any:
    """A decoder built from the advertised schema alone (independent of tsla_msgs_py.cdr)."""
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory

    schema = Schema(id=1, name=channel["schemaName"], encoding=channel["schemaEncoding"],
                    data=channel["schema"].encode())
    decode = DecoderFactory().decoder_for(channel["encoding"], schema)
    assert decode is not None
    return decode


async def _receive(url: str, topics: list[str], want: int = 3,
                   timeout: float = 60.0) -> tuple[dict[str, dict[str, Any]],
                                                     dict[str, list[tuple[int, bytes]]]]:
    """Connect, subscribe to ``topics`` and collect ``want`` messages of each:
    ``(advertised channels by topic, [(log time ns, payload)] by topic)``."""
    import websockets
    from websockets.typing import Subprotocol

    async with websockets.connect(url, subprotocols=[Subprotocol(SUBPROTOCOL)]) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        channels: dict[str, dict[str, Any]] = {}
        got: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
        by_sub: dict[int, str] = {}
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] == "advertise":
                    new = [c for c in msg["channels"] if c["topic"] in topics]
                    for c in new:
                        channels[c["topic"]] = c
                        by_sub[len(by_sub) + 1] = c["topic"]
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": sid, "channelId": channels[t]["id"]}
                        for sid, t in by_sub.items() if channels[t] in new]}))
                continue
            assert frame[0] == 0x01  # MessageData: opcode, subscription id, log time, payload
            sid, log_time = struct.unpack_from("<IQ", frame, 1)
            got[by_sub[sid]].append((log_time, bytes(frame[13:])))
            if all(len(v) >= want for v in got.values()):
                break
        return channels, got


def test_link_serves_cdr_with_its_schema_to_a_protocol_client() -> None:
    """Without ROS: bytes logged on the link reach a subscribed client unchanged, with the
    log time given, and decode with the advertised schema to what was encoded."""
    link = FoxgloveLink(channel_specs(["lqr"]), port=0)
    try:
        data = bytes(JointStateEncoder(("cart", "pole"))(12, 500, (0.25, 3.0), (-0.5, 0.125),
                                                         (1.5, 0.0)))
        assert header_stamp_ns(data) == 12 * 10**9 + 500

        async def run() -> Any:
            task = asyncio.create_task(_receive(link.url, ["/joint_states"], want=1,
                                                timeout=20.0))
            while not task.done():  # until the client's subscription is in
                link.log("/joint_states", data, 12 * 10**9 + 500)
                await asyncio.sleep(0.05)
            return task.result()

        channels, got = asyncio.run(run())
    finally:
        link.stop()
    ch = channels["/joint_states"]
    assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == (
        "cdr", "ros2msg", "sensor_msgs/msg/JointState")
    log_time, payload = got["/joint_states"][0]
    assert payload == data and log_time == 12 * 10**9 + 500
    msg = _decoder(ch)(payload)
    assert list(msg.name) == ["cart", "pole"]
    assert list(msg.position) == [0.25, 3.0] and list(msg.velocity) == [-0.5, 0.125]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 500)


def test_busy_port_moves_and_says_so() -> None:
    first = FoxgloveLink(channel_specs([]), port=0)
    try:
        second = FoxgloveLink(channel_specs([]), port=first.port)
        try:
            assert second.port != first.port and "was busy" in second.describe()
        finally:
            second.stop()
    finally:
        first.stop()


@pytest.mark.ros
@pytest.mark.slow
def test_tsla_up_foxglove_streams_live_samples(tmp_path: Path) -> None:
    """``tsla up --foxglove``: a protocol client gets joint_states, the mux's commands,
    diagnostics and the markers of the running graph, and they decode to the loop's
    values (the pendulum held upright, commands stamped with samples)."""
    proc = subprocess.Popen([str(TSLA), "up", "--mode", "realtime", "--controllers", "lqr",
                             "--foxglove", "--port", "0", "--log-dir", str(tmp_path)],
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert proc.stderr is not None
        lines: list[str] = []
        url = ""
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and not url:
            line = proc.stderr.readline()
            if not line and proc.poll() is not None:
                break
            lines.append(line)
            m = re.search(r"foxglove: serving (ws://\S+?),", line)
            url = m.group(1) if m else ""
        assert url.startswith("ws://127.0.0.1:"), "".join(lines)
        topics = ["/joint_states", "/cmd_force", "/diagnostics", "/visualization"]
        channels, got = asyncio.run(_receive(url, topics, want=10))
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
        proc.communicate(timeout=60)
    assert all(len(got[t]) >= 3 for t in topics), {t: len(v) for t, v in got.items()}
    states = [_decoder(channels["/joint_states"])(p) for _, p in got["/joint_states"]]
    stamped = 0
    for (log_time, _), s in zip(got["/joint_states"], states, strict=True):
        assert list(s.name) == ["cart", "pole"]
        assert abs(s.position[1] - math.pi) < 0.5  # held upright by LQR
        stamp = s.header.stamp.sec * 10**9 + s.header.stamp.nanosec
        if stamp:  # sample 0 (the held start) is logged at the node's clock instead
            stamped += 1
            assert log_time == stamp
    assert stamped
    commands = [_decoder(channels["/cmd_force"])(p) for _, p in got["/cmd_force"]]
    assert all(math.isfinite(c.wrench.force.x) for c in commands)
    diag = [_decoder(channels["/diagnostics"])(p) for _, p in got["/diagnostics"]]
    names = {st.name for d in diag for st in d.status}
    assert "tsla/plant" in names or "tsla/mux" in names
    markers = _decoder(channels["/visualization"])(got["/visualization"][0][1])
    assert {m.ns for m in markers.markers} >= {"track", "force"}
