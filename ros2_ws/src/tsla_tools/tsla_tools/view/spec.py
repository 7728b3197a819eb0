"""Parameters of the view node, declared once (no ROS import)."""

from __future__ import annotations

from tsla_msgs_py.paramspec import Param, ParamSpec, ParamType, Range
from tsla_msgs_py.topics import DISTURBANCE_NODE, MUX_NODE, PLANT_NODE, VIEW_NODE

BOOL, INT, DOUBLE, STRING = ParamType.BOOL, ParamType.INT, ParamType.DOUBLE, ParamType.STRING
POSITIVE = Range(0.0, None, low_open=True)
NON_NEGATIVE = Range(0.0, None)
DEFAULT_BIND = "127.0.0.1"

VIEW_SPEC = ParamSpec(VIEW_NODE, (
    Param("port", INT, 8080, "HTTP port of the page (0: any free port); a busy port is "
          "replaced by the next free one, and the URL printed says which", range=Range(0, 65535),
          startup_only=True),
    Param("bind", STRING, DEFAULT_BIND, "address the page is served on: 127.0.0.1 is this "
          "machine only; 0.0.0.0 is every interface, with no authentication", required=True,
          startup_only=True, hint="e.g. -p bind:=127.0.0.1 (the default: this machine only)"),
    Param("fps", DOUBLE, 30.0, "display rate: the scene and the markers sample the newest "
          "state at this rate (never per message)", "Hz", range=Range(1.0, 120.0),
          startup_only=True),
    Param("chart_rate", DOUBLE, 5.0, "strip-chart refresh rate", "Hz",
          range=Range(0.5, 60.0), startup_only=True),
    Param("window", DOUBLE, 10.0, "strip-chart span (plant time)", "s",
          range=Range(1.0, 120.0), startup_only=True),
    Param("stale_after", DOUBLE, 0.5, "no joint_states for this long (wall time): the page "
          "says 'no data' and markers stop", "s", range=POSITIVE),
    Param("controls", BOOL, True, "show the page's controls (switch, knock, noise, reset); "
          "false for a replay, which has no plant or mux to drive", startup_only=True),
    Param("markers", BOOL, True, "publish visualization (visualization_msgs/MarkerArray) at "
          "the display rate"),
    Param("frame_id", STRING, "world", "fixed frame of the markers", required=True),
    Param("force_scale", DOUBLE, 0.02, "length of the force arrow per newton", "m/N",
          range=POSITIVE),
    Param("model.pole_length", DOUBLE, 0.0, "l, hinge to the pendulum's centre of mass (the "
          "rod is 2 l); 0: the plant's model.pole_length (0.3 until it answers)", "m",
          range=NON_NEGATIVE),
    Param("track_limit", DOUBLE, 0.0, "stops drawn at +-track_limit; 0: the plant's "
          "track_limit; .inf: no stops", "m", range=NON_NEGATIVE, allow_inf=True),
    Param("track_length", DOUBLE, 1.0, "half length of the drawn track when it has no stops",
          "m", range=POSITIVE),
    Param("plant_node", STRING, PLANT_NODE, "the plant (its ~/reset, its model.pole_length "
          "and track_limit)", required=True, startup_only=True),
    Param("mux_node", STRING, MUX_NODE, "the mux (its active parameter)", required=True,
          startup_only=True),
    Param("disturbance_node", STRING, DISTURBANCE_NODE, "the disturbance node (its impulse.* "
          "and noise.* parameters, its ~/impulse)", required=True, startup_only=True),
    Param("service_timeout", DOUBLE, 3.0, "wait at most this long for a node to answer a "
          "control", "s", range=Range(0.0, 60.0, low_open=True)),
), package="tsla_tools", executable="view",
    summary="serves a live page of the loop on 127.0.0.1 (cart-pole, strip charts, "
            "controls) and publishes visualization markers")

SPECS: tuple[ParamSpec, ...] = (VIEW_SPEC,)
"""Every node spec of this module (the README generator reads it)."""
