"""``short_lived_participant``: the transport a short-lived tool's participant is created with."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import pytest

from tsla_msgs_py import runtime
from tsla_msgs_py.runtime import (
    PROFILES_ENV,
    RANGE_ENV,
    SHORT_LIVED_PROFILE,
    TRANSPORTS_ENV,
    short_lived_participant,
)


@pytest.fixture
def fresh(monkeypatch: pytest.MonkeyPatch) -> pytest.MonkeyPatch:
    """A process with no rclpy context up and none of the variables set."""
    monkeypatch.setattr(runtime.rclpy, "ok", lambda: False)
    for name in (TRANSPORTS_ENV, PROFILES_ENV, RANGE_ENV):
        monkeypatch.delenv(name, raising=False)
    return monkeypatch


def test_on_the_default_range_the_participant_gets_udp_only(fresh: pytest.MonkeyPatch) -> None:
    with short_lived_participant():
        assert os.environ[TRANSPORTS_ENV] == "UDPv4"  # what Fast DDS reads at creation
        assert RANGE_ENV not in os.environ and PROFILES_ENV not in os.environ
    assert TRANSPORTS_ENV not in os.environ  # the loop's nodes keep shared memory
    with pytest.raises(RuntimeError), short_lived_participant():
        raise RuntimeError("a failed tool")
    assert TRANSPORTS_ENV not in os.environ  # restored on errors too


def test_on_localhost_the_participant_gets_the_localhost_udp_profile(
        fresh: pytest.MonkeyPatch) -> None:
    fresh.setenv(RANGE_ENV, "LOCALHOST")
    with short_lived_participant():
        # rmw_fastrtps would pick shared memory itself for LOCALHOST: it must not pick
        assert os.environ[RANGE_ENV] == "SYSTEM_DEFAULT"
        with open(os.environ[PROFILES_ENV], encoding="utf-8") as f:
            profile = f.read()
    assert profile == SHORT_LIVED_PROFILE
    root = ET.fromstring(profile)  # valid XML, and what it says:
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    assert root.findtext(".//d:transport_descriptor/d:type", namespaces=ns) == "UDPv4"
    assert root.findtext(".//d:interfaceWhiteList/d:address", namespaces=ns) == "127.0.0.1"
    assert root.findtext(".//d:useBuiltinTransports", namespaces=ns) == "false"
    assert os.environ[RANGE_ENV] == "LOCALHOST" and PROFILES_ENV not in os.environ


def test_the_users_own_choices_and_a_running_context_are_left_alone(
        fresh: pytest.MonkeyPatch) -> None:
    fresh.setenv(TRANSPORTS_ENV, "SHM")
    with short_lived_participant():
        assert os.environ[TRANSPORTS_ENV] == "SHM"
    fresh.setenv(RANGE_ENV, "LOCALHOST")
    fresh.setenv(PROFILES_ENV, "/etc/my_profiles.xml")
    with short_lived_participant():
        assert os.environ[PROFILES_ENV] == "/etc/my_profiles.xml"
        assert os.environ[RANGE_ENV] == "LOCALHOST"
    fresh.delenv(PROFILES_ENV)
    fresh.setattr(runtime.rclpy, "ok", lambda: True)  # profiles already loaded here
    with short_lived_participant():
        assert PROFILES_ENV not in os.environ and os.environ[RANGE_ENV] == "LOCALHOST"


PROBE = """
import os, sys, time, rclpy
from tsla_msgs_py.runtime import short_lived_participant
def shm():  # the shared-memory files this process maps (segments and ports)
    d = f"/proc/{os.getpid()}/map_files"
    names = {os.path.basename(os.readlink(os.path.join(d, f))) for f in os.listdir(d)}
    return sorted(n for n in names if n.startswith("fastrtps_"))
import contextlib
with short_lived_participant() if sys.argv[1] == "short" else contextlib.nullcontext():
    rclpy.init()
    node = rclpy.create_node("transport_probe")
time.sleep(0.3)
print(len(shm()))
"""


@pytest.mark.ros
@pytest.mark.parametrize(("how", "maps_shm"), [("short", False), ("default", True)])
def test_a_participant_made_inside_maps_no_shared_memory(how: str, maps_shm: bool) -> None:
    """Fast DDS maps a ``/dev/shm/fastrtps_*`` segment for a participant with the
    shared-memory transport: one made inside :func:`short_lived_participant` maps none
    (a process of its own, alone in it, on the suite's LOCALHOST range; the default is the
    control). That such tools still find the graph is ``tsla disturb``'s and ``tsla
    switch``'s tests (test_disturbance_node.py, test_up.py)."""
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in (TRANSPORTS_ENV, PROFILES_ENV)}
    out = subprocess.run([sys.executable, "-c", PROBE, how], capture_output=True, text=True,
                         timeout=60, env=env, check=True)
    assert (int(out.stdout.split()[-1]) > 0) is maps_shm, out.stdout
