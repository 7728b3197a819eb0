"""Two hosts on one machine: two network namespaces joined by a veth pair.

:class:`TwoHosts` makes namespaces ``<tag>a`` and ``<tag>b``, one end of a veth pair in each,
with the two addresses of a private /30 (:data:`SUBNET`) that exist only inside them, and
deletes both namespaces (which deletes the pair) on exit, even after a failure. A process
started with :meth:`TwoHosts.popen` runs in one namespace with the DDS settings of two
machines on one LAN (:data:`DDS_ENV`: Fast DDS on UDPv4 only, no shared memory, discovery
over the subnet by multicast). Used by ``tests/workspace/test_two_hosts.py`` and the
``twohost`` section of ``make bench``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO

SUBNET = "10.213.7.0/30"
"""The veth pair's /30: ``.1`` in namespace a, ``.2`` in namespace b."""
ADDRESSES = ("10.213.7.1", "10.213.7.2")
DDS_ENV = {
    "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
    "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
}
"""What each host sets: UDP only (two machines share no memory), discovery on the subnet."""


def unavailable() -> str | None:
    """Why namespaces cannot be made here (one line), or None."""
    if shutil.which("ip") is None:
        return "two-host test: no 'ip' command (iproute2: apt-get install -y iproute2)"
    if os.geteuid() != 0:
        return "two-host test: network namespaces need root (CI runs as root)"
    return None


def _ip(*args: str) -> None:
    result = subprocess.run(["ip", *args], capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise OSError(f"ip {' '.join(args)}: {result.stderr.strip() or result.returncode}")


class TwoHosts:
    """Namespaces ``<tag>a`` (:data:`ADDRESSES` [0]) and ``<tag>b`` ([1]), joined by veth.

    ``tag`` must be unique among the namespaces that exist at once (the pid does it).
    """

    def __init__(self, tag: str) -> None:
        self.names = (f"{tag}a", f"{tag}b")
        self.procs: list[subprocess.Popen[bytes]] = []
        self._logs: list[IO[bytes]] = []

    def __enter__(self) -> TwoHosts:
        a, b = self.names
        try:
            _ip("netns", "add", a)
            _ip("netns", "add", b)
            _ip("link", "add", "veth0", "netns", a, "type", "veth", "peer", "name", "veth0",
                "netns", b)
            for ns, addr in zip(self.names, ADDRESSES, strict=True):
                _ip("-n", ns, "addr", "add", f"{addr}/30", "dev", "veth0")
                _ip("-n", ns, "link", "set", "lo", "up")
                _ip("-n", ns, "link", "set", "veth0", "up")
                # DDS discovery multicasts (239.255.0.1): route it over the pair, which is
                # this namespace's only link
                _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "veth0")
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def popen(self, host: int, cmd: Sequence[str], log: Path,
              env: Mapping[str, str] | None = None) -> subprocess.Popen[bytes]:
        """Start ``cmd`` in namespace ``host`` (0: a, 1: b) with :data:`DDS_ENV`, output to
        ``log``; :meth:`close` stops it."""
        out = open(log, "wb")
        self._logs.append(out)
        full = {**os.environ, **DDS_ENV, **(env or {})}
        proc = subprocess.Popen(["ip", "netns", "exec", self.names[host], *cmd], stdout=out,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=full,
                                start_new_session=True)
        self.procs.append(proc)
        return proc

    def stop_all(self, timeout: float = 10.0) -> None:
        """SIGINT every process started here, then SIGKILL what is left after ``timeout``."""
        import signal

        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGKILL, 5.0)):
            for p in self.procs:
                if p.poll() is None:
                    try:
                        os.killpg(p.pid, sig)
                    except ProcessLookupError:
                        pass
            for p in self.procs:
                try:
                    p.wait(timeout=wait)
                except subprocess.TimeoutExpired:
                    pass
        for f in self._logs:
            f.close()

    def close(self) -> None:
        """Stop every process, then delete both namespaces (and with them the veth pair)."""
        self.stop_all()
        for ns in self.names:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)


def probe(out: Path, stop_time: float, timeout: float) -> int:
    """Run in a namespace: record ``joint_states`` and the plant's diagnostics until the
    sample stamped ``stop_time`` [s] and one diagnostics message after it, then write
    ``{"samples": [[t, x, xdot, theta, thetadot, effort, wall], ...], "diagnostics":
    [{...}]}`` (``wall``: this process's monotonic clock at arrival [s])
    to ``out``. Exit code 0, or 3 if ``timeout`` [s] passed first (what it has is written).
    """
    import json
    import time

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from tsla_msgs_py import qos, topics
    from tsla_msgs_py.convert import joint_state_to_state
    from tsla_msgs_py.plant_time import PlantTime

    rclpy.init()
    node = rclpy.create_node("two_host_probe")
    samples: list[list[float]] = []
    diagnostics: list[dict[str, str]] = []
    last = {"at": -1}
    plant_time = PlantTime()  # realtime stamps are system time

    def on_state(msg: JointState) -> None:
        state, effort, stamp = joint_state_to_state(msg)
        samples.append([plant_time.seconds(stamp), *map(float, state), float(effort),
                        time.monotonic()])

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name == "tsla/plant":
                diagnostics.append({kv.key: kv.value for kv in st.values})
                if samples and samples[-1][0] >= stop_time - 1e-6 and last["at"] < 0:
                    last["at"] = len(diagnostics)

    node.create_subscription(JointState, topics.JOINT_STATES, on_state, qos.STATE_QOS)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag,
                             qos.DIAGNOSTICS_QOS)
    deadline = time.monotonic() + timeout
    while last["at"] < 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    out.write_text(json.dumps({"samples": samples, "diagnostics": diagnostics}))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if last["at"] >= 0 else 3


if __name__ == "__main__":
    import argparse
    import sys

    parser = argparse.ArgumentParser(description="two-host probe: record joint_states and "
                                     "the plant's diagnostics to a JSON file")
    parser.add_argument("out", type=Path)
    parser.add_argument("--stop-time", type=float, required=True)
    parser.add_argument("--timeout", type=float, default=120.0)
    args = parser.parse_args()
    sys.exit(probe(args.out, args.stop_time, args.timeout))
