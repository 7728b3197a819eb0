"""The one registry of controllers: every name the graph, the CLI and the report use.

A controller has one name everywhere: its node name, its mux channel, its command topic
(``controllers/<name>/cmd_force``), its ``ros2 run tsla_controllers <name>`` executable,
its key in scenarios, ``metrics.json`` and the results tree. Only the report's display
name differs (the paper calls the stage-2 ANFIS "TS-LA"). Plain data, no ROS import.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

from tsla_controllers.errors import UnknownControllerError

PACKAGE = "tsla_controllers"


@dataclass(frozen=True)
class ControllerInfo:
    """One controller of the graph.

    Attributes
    ----------
    name : str
        Node, mux channel, topic, executable, scenario and results name.
    display : str
        Name in the report's tables and figures.
    module : str
        Python module of the node (``python -m <module> <name>`` runs it).
    description : str
        One line for ``--help`` texts.
    needs_model : bool
        The node needs a trained model file (its ``model`` parameter).
    """

    name: str
    display: str
    module: str
    description: str
    needs_model: bool = False

    @property
    def executable(self) -> str:
        """``ros2 run tsla_controllers <executable>``."""
        return self.name

    def node_class(self) -> type:
        """The node class (imports :attr:`module`, which maps names to classes in ``NODES``)."""
        import importlib

        return importlib.import_module(self.module).NODES[self.name]  # type: ignore[no-any-return]

    @property
    def entry_point(self) -> str:
        """The ``console_scripts`` entry of ``setup.py``."""
        return f"{self.name} = {self.module}:{self.name}_main"


_NODES = "tsla_controllers.nodes.controller_node"

CONTROLLERS: tuple[ControllerInfo, ...] = (
    ControllerInfo("pi", "PI", _NODES, "PI on the pole angle (paper Table 3 gains)"),
    ControllerInfo("pid", "PID", _NODES, "PID on the pole angle (paper Table 4 gains)"),
    ControllerInfo("lqr", "LQR", _NODES,
                   "LQR on the linearised model (CARE; equal to python-control lqr)"),
    ControllerInfo("anfis", "TS-LA", _NODES, "the trained ANFIS (stage 2 of TS-LA)",
                   needs_model=True),
    ControllerInfo("mpc", "MPC", "tsla_controllers.nodes.mpc_node",
                   "constrained linear MPC (OSQP): voltage and track limits; the ANFIS's "
                   "teacher"),
)
"""Every controller, in the report's order (the paper's tables: PI, PID, then LQR and TS-LA)."""

NAMES: tuple[str, ...] = tuple(c.name for c in CONTROLLERS)
"""Controller names in the report's order."""

MUX_NONE = "none"
"""The mux's ``active`` value that forwards nothing."""


def get(name: str) -> ControllerInfo:
    """The controller called ``name``.

    Raises
    ------
    UnknownControllerError
        Naming the value, the known names and the nearest one.
    """
    for info in CONTROLLERS:
        if info.name == name:
            return info
    raise UnknownControllerError(name, NAMES)


def nearest(name: str, known: tuple[str, ...] = NAMES) -> str | None:
    """The known name closest to ``name`` (for "did you mean" hints), or None."""
    close = difflib.get_close_matches(str(name), known, n=1, cutoff=0.5)
    return close[0] if close else None


def display(name: str) -> str:
    """Display name of a controller (unknown names are upper-cased)."""
    for info in CONTROLLERS:
        if info.name == name:
            return info.display
    return name.upper()


def order_key(name: str) -> tuple[int, str]:
    """Sort key: the registry's order, then unknown names alphabetically."""
    return (NAMES.index(name) if name in NAMES else len(NAMES), name)
