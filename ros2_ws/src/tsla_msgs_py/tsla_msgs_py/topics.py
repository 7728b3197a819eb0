"""Topic, joint, service and parameter names of the TS-LA graph (no ROS import).

Names are relative (no leading slash) unless ROS fixes them, so a whole graph can be
pushed into a namespace.
"""

from __future__ import annotations

JOINT_STATES = "joint_states"
TRUE_STATE = "true_state"
"""The exact simulated state (same stamp as joint_states) when the sensors are not exact."""
CMD_FORCE = "cmd_force"
DISTURBANCE = "disturbance"
DIAGNOSTICS = "diagnostics"
CLOCK = "/clock"
VISUALIZATION = "visualization"
"""Markers of the view node (visualization_msgs/MarkerArray): cart, pole, track, force."""
CONTROLLERS_ACTIVE = "controllers/active"
"""The mux latches the active controller's name here (std_msgs/String)."""

JOINT_CART = "cart"
JOINT_POLE = "pole"
JOINT_NAMES = (JOINT_CART, JOINT_POLE)

MUX_NODE = "mux"
PLANT_NODE = "plant"
DISTURBANCE_NODE = "disturbance"
RECORDER_NODE = "recorder"
REPLAY_NODE = "replay"
VIEW_NODE = "view"


def controller_cmd_topic(name: str) -> str:
    """Topic of a controller's command: ``controllers/<name>/cmd_force``."""
    return f"controllers/{name}/cmd_force"


TYPE_JOINT_STATE = "sensor_msgs/msg/JointState"
TYPE_WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
TYPE_DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
TYPE_CLOCK = "rosgraph_msgs/msg/Clock"
TYPE_STRING = "std_msgs/msg/String"
