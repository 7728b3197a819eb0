"""Parameters of the tools' nodes (disturbance, recorder, replay), declared once (no ROS
import: the README generator and the launcher can read them without rclpy)."""

from __future__ import annotations

from tsla_msgs_py.inputs import LIMITS
from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType, Range
from tsla_msgs_py.topics import DISTURBANCE_NODE, RECORDER_NODE, REPLAY_NODE
from tsla_plant.disturbance import Target
from tsla_tools.bag.writer import COMPRESSIONS, DEFAULT_CHUNK_PERIOD, DEFAULT_CHUNK_SIZE

BOOL, INT, DOUBLE, STRING = ParamType.BOOL, ParamType.INT, ParamType.DOUBLE, ParamType.STRING
STRINGS = ParamType.STRING_ARRAY
POSITIVE = Range(0.0, None, low_open=True)
NON_NEGATIVE = Range(0.0, None)
MAGNITUDE = Range(-LIMITS.force, LIMITS.force)
"""Impulse amplitudes: within the force every node takes as plausible (``inputs.LIMITS``),
the bound ``tsla disturb`` applies too."""
POWER = Range(0.0, LIMITS.force)
"""Noise power: the same bound, as ``tsla disturb --power``."""
TARGETS = tuple(t.value for t in Target)
PACKAGE = "tsla_tools"

DISTURBANCE_SPEC = ParamSpec(DISTURBANCE_NODE, (
    Param("impulse.magnitude", DOUBLE, 10.0, "impulse amplitude: N on the cart, N m on the "
          "pole hinge (any sign)", "N or N m", range=MAGNITUDE),
    Param("impulse.width", DOUBLE, 0.1, "impulse width; area = magnitude * width", "s",
          range=POSITIVE),
    Param("impulse.target", STRING, "cart", "cart (force.x) or pole (hinge torque.z)",
          choices=TARGETS),
    Param("impulse.times", ParamType.DOUBLE_ARRAY, (), "impulse onsets in plant time (the "
          "joint_states stamps)", "s"),
    Param("noise.enabled", BOOL, False, "band-limited white noise on/off"),
    Param("noise.power", DOUBLE, 0.1, "noise power (PSD height); variance of the held "
          "samples = power / ts", "N^2 s or N^2 m^2 s", range=POWER),
    Param("noise.ts", DOUBLE, 0.1, "noise sample-and-hold period", "s", range=POSITIVE),
    Param("noise.seed", INT, 23341, "noise seed", range=Range(0, None)),
    Param("noise.target", STRING, "cart", "cart (force.x) or pole (hinge torque.z)",
          choices=TARGETS),
    Param("noise.start", DOUBLE, 0.0, "the noise grid starts here, in plant time; < 0: at "
          "the first sample after the noise parameters were set", "s"),
    Param("noise.stop", DOUBLE, 0.0, "noise off from here, in plant time (exclusive); <= 0 "
          "or .inf: never", "s", allow_inf=True),
), package=PACKAGE, executable="disturbance",
    summary="impulses (two cascaded steps) and seeded band-limited white noise, one message "
            "per joint_states sample")

RECORDER_SPEC = ParamSpec(RECORDER_NODE, (
    Param("output", STRING, "", "bag directory to create; refused if it holds a bag",
          required=True, startup_only=True,
          hint="give the bag directory to create (e.g. -p output:=bags/run1)"),
    Param("topics", STRINGS, ("",), "topics to record (relative names resolve in the node's "
          "namespace); empty: every topic except hidden /_... ones"),
    Param("compression", STRING, "zstd", "MCAP chunk compression", choices=COMPRESSIONS,
          startup_only=True),
    Param("discovery_period", DOUBLE, 1.0, "graph re-scan period for new topics", "s",
          range=POSITIVE),
    Param("chunk_size", INT, DEFAULT_CHUNK_SIZE, "a chunk is closed at this size", "bytes",
          range=Range(1, None), startup_only=True),
    Param("chunk_period", DOUBLE, DEFAULT_CHUNK_PERIOD, "a chunk is closed at this age, so "
          "a recorder killed hard loses at most about this much", "s", range=POSITIVE,
          startup_only=True),
), package=PACKAGE, executable="recorder",
    summary="records topics into a rosbag2-compatible MCAP bag directory")

REPLAY_SPEC = ParamSpec(REPLAY_NODE, (
    Param("bag", STRING, "", "bag directory or .mcap file", required=True, startup_only=True,
          hint="give the bag directory (e.g. -p bag:=bags/run1)"),
    Param("rate", DOUBLE, 1.0, "playback speed factor", range=Range(0.0, 1000.0, low_open=True),
          startup_only=True),
    Param("loop", BOOL, False, "start over at the end", startup_only=True),
    Param("clock", BOOL, False, "publish /clock from the bag's time", startup_only=True),
    Param("clock_hz", DOUBLE, 40.0, "/clock rate (ros2 bag play's default)", "Hz",
          range=Range(0.0, 1000.0, low_open=True), startup_only=True),
    Param("topics", STRINGS, ("",), "topics to play (with or without the leading /); empty: "
          "all", startup_only=True),
    Param("start_offset", DOUBLE, 0.0, "skip this much from the bag's start (below the "
          "length of the played topics)", "s", range=NON_NEGATIVE, startup_only=True),
    Param("delay", DOUBLE, 0.0, "extra wait after the subscribers matched, before the first "
          "message", "s", range=Range(0.0, 600.0), startup_only=True),
    Param("match_timeout", DOUBLE, 10.0, "before playing, wait at most this long until every "
          "publisher has matched every (QoS-compatible) subscriber the graph has on its topic",
          "s", range=Range(0.0, 3600.0), startup_only=True),
    Param("match_settle", DOUBLE, 3.5, "... and until neither the graph's nodes nor its "
          "subscribers on the played topics changed for this long (DDS discovery between "
          "processes can take one 3 s announcement period; a recorder subscribes when it "
          "discovers a topic: tsla record re-scans every 1 s); 0: no settling", "s",
          range=Range(0.0, 600.0), startup_only=True),
    Param("wait_subscribers", INT, 0, "... and until every publisher has at least this many "
          "subscribers", range=Range(0, 1000), startup_only=True),
), package=PACKAGE, executable="replay",
    summary="plays a bag back with ros2 bag play semantics")

SPECS: tuple[ParamSpec, ...] = (DISTURBANCE_SPEC, RECORDER_SPEC, REPLAY_SPEC)
"""Every node spec of this package (the README generator reads it)."""
