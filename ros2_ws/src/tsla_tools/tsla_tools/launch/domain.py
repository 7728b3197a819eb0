"""One graph per ROS domain: find a TS-LA graph that already runs where ``tsla up`` starts.

Two graphs on one ``ROS_DOMAIN_ID`` cross-feed: each plant's samples reach both sets of
controllers, and each mux drives both plants. ``tsla up`` looks before it starts anything
(:func:`refuse_if_busy`). Discovery on a loaded machine can take longer than that look,
so it looks again while its own graph comes up (:func:`newcomer_error`): a second
``plant`` or ``mux`` on the domain means two graphs, and the younger one stops and
says so. Age is told by the launcher's node name, ``tsla_up_<start time in ns>``; nodes
started by hand (``ros2 run``) have no launcher, and a graph started by hand counts as
the older one. A node the supervisor restarted is no newcomer: a killed process stays in
discovery until its participant's lease runs out, so its name may show once more per
restart meanwhile.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tsla_tools.errors import DomainBusyError

if TYPE_CHECKING:
    from rclpy.node import Node

LAUNCHER_PREFIX = "tsla_up_"
"""Name of ``tsla up``'s own node, followed by its start time [ns since the epoch]."""
WATCH_S = 30.0
"""How long after its start ``tsla up`` keeps looking for an older graph [s]."""
SINGLETONS = ("plant", "mux")
"""Nodes of which one graph has exactly one."""


def launcher_name(started_ns: int | None = None) -> str:
    """The node name of a ``tsla up`` started at ``started_ns`` (now by default)."""
    return f"{LAUNCHER_PREFIX}{time.time_ns() if started_ns is None else started_ns}"


def launcher_started_ns(name: str) -> int | None:
    """The start time in a launcher's node name, or None for any other name."""
    digits = name[len(LAUNCHER_PREFIX):]
    if not name.startswith(LAUNCHER_PREFIX) or not digits.isdigit():
        return None
    return int(digits)


@dataclass(frozen=True)
class DomainView:
    """What one look at the domain's graph found."""

    counts: dict[str, int]
    """How many nodes of each :data:`SINGLETONS` name run."""
    launchers: tuple[int, ...]
    """The start times of the ``tsla up`` launchers that run [ns]."""
    state_publishers: int
    """Publishers of ``/joint_states``."""

    @classmethod
    def look(cls, node: Node) -> DomainView:
        names = [n for n, _ns in node.get_node_names_and_namespaces()]
        starts = (launcher_started_ns(n) for n in names)
        return cls(counts={s: names.count(s) for s in SINGLETONS},
                   launchers=tuple(t for t in starts if t is not None),
                   state_publishers=node.count_publishers("/joint_states"))

    def found(self, more_than: int, restarted: Mapping[str, int] | None = None) -> list[str]:
        """The singleton names that run more than ``more_than`` times (plus, for a name in
        ``restarted``, its number of restarts: the killed processes may still show)."""
        extra = restarted or {}
        return [s for s in SINGLETONS if self.counts[s] > more_than + extra.get(s, 0)]


def busy_error(what: str) -> DomainBusyError:
    """The error that names the domain, what runs there, and the way out."""
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    return DomainBusyError(
        f"another graph runs on ROS_DOMAIN_ID={domain} ({what}): two graphs on one domain "
        "drive each other's plants. Stop it, or start this one on another domain, e.g. "
        f"ROS_DOMAIN_ID={(int(domain) + 1) % 101} tsla up ...")


def refuse_if_busy(node: Node, wait: float = 2.0) -> None:
    """Before anything of ours runs: any plant, mux or ``joint_states`` publisher that
    discovery shows within ``wait`` seconds belongs to another graph.

    Raises
    ------
    DomainBusyError
        Naming the domain, what was found, and the way out.
    """
    import rclpy

    deadline = time.monotonic() + wait
    view = DomainView.look(node)
    while time.monotonic() < deadline and not (view.found(0) or view.state_publishers):
        rclpy.spin_once(node, timeout_sec=0.05)
        view = DomainView.look(node)
    found = view.found(0)
    if found:
        raise busy_error(f"nodes {', '.join(found)} found")
    if view.state_publishers:
        raise busy_error("a joint_states publisher found")


def newcomer_error(node: Node, own_name: str,
                   restarted: Mapping[str, int] | None = None) -> DomainBusyError | None:
    """While our graph runs: the error to stop with if another, older graph shares the
    domain (a second plant or mux, and no launcher younger than ours among the others),
    else None. The older graph's launcher sees the same two plants and goes on.
    ``restarted``: our nodes the supervisor restarted, and how often (see the module
    docstring)."""
    view = DomainView.look(node)
    found = view.found(1, restarted)
    if not found:
        return None
    own = launcher_started_ns(own_name)
    others = [t for t in view.launchers if t != own]
    if own is not None and others and all(t > own for t in others):
        return None  # the others are younger: they stop
    return busy_error(f"a second {' and a second '.join(found)} appeared on the domain "
                      "while this graph started")
