"""Figures of the teacher study (PNG, :mod:`tsla_tools.figure`).

- :func:`plot_comparison`: three panels (region along phi [deg], along x [m], largest
  knock [N m]); per actuator limit a group of bars, one per controller.
- :func:`plot_trajectories`: per actuator limit, phi [deg], x [m] and the amplifier
  voltage [V] against t [s] of every controller from the same hard start.
- :func:`plot_coverage`: the stage-1 pairs in the (phi, phidot) and (x, xdot) planes,
  commands on the amplifier's limit highlighted.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, TypedDict

import numpy as np

from tsla_controllers import registry
from tsla_tools.figure import new_figure, save_png
from tsla_tools.teacher.checks import STUDENT
from tsla_tools.teacher.records import ControllerResult, StudyRecord
from tsla_tools.teacher.scenario import DEFAULT_TEACHER

if TYPE_CHECKING:
    from tsla_plant.integrate import Trajectory


def legend(name: str, teacher: str) -> str:
    """A controller's legend entry: its registry display name, with its role."""
    if name == STUDENT:
        return f"ANFIS trained on {registry.display(teacher)}"
    if name == teacher:
        return f"{registry.display(name)} (teacher)"
    return registry.display(name)


class _LineStyle(TypedDict):
    """The matplotlib line keywords of one controller's curves."""

    color: str
    label: str
    linestyle: str
    linewidth: float


def plot_comparison(record: StudyRecord, path: Path) -> Path:
    """Bars of the three robustness measures (module docstring)."""
    fig = new_figure((11.0, 3.8))
    panels: tuple[tuple[str, Callable[[ControllerResult], float]], ...] = (
        ("region along φ [deg]", lambda r: math.degrees(r.roa_phi)),
        ("region along x [m]", lambda r: r.roa_x),
        ("largest knock [N m, 0.1 s]", lambda r: r.max_knock))
    names = [c.controller for c in record.teachers[0].controllers]
    teacher = record.teachers[0].teacher
    width = 0.8 / max(len(names), 1)
    for i, (title, get) in enumerate(panels):
        ax = fig.add_subplot(1, 3, i + 1)
        for j, name in enumerate(names):
            xs = [k + (j - (len(names) - 1) / 2) * width for k in range(len(record.teachers))]
            ys = [get(t.result(name)) for t in record.teachers]
            ax.bar(xs, ys, width, color=registry.color(name), label=legend(name, teacher))
        ax.set_xticks(range(len(record.teachers)))
        ax.set_xticklabels([f"±{t.v_max:g} V" for t in record.teachers])
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        if i == 0:
            ax.legend(fontsize=7, loc="lower right")
    return save_png(fig, path)


def plot_trajectories(runs: Mapping[str, Mapping[str, Trajectory]],
                      voltages: Mapping[str, Mapping[str, Sequence[float]]],
                      title: Mapping[str, str],
                      path: Path, controllers: Mapping[str, str] | None = None) -> Path:
    """``runs[teacher][controller]`` trajectories; ``voltages[teacher][controller]`` the
    held amplifier voltage per tick [V]; ``title[teacher]`` the panel title;
    ``controllers[teacher]`` the controller that taught (default the MPC)."""
    teachers = list(runs)
    fig = new_figure((11.0, 2.9 * len(teachers)))
    for i, t in enumerate(teachers):
        axes = [fig.add_subplot(len(teachers), 3, 3 * i + j + 1) for j in range(3)]
        taught = (controllers or {}).get(t, DEFAULT_TEACHER)
        for name, tr in runs[t].items():
            dev = tr.deviation
            kw: _LineStyle = {"color": registry.color(name), "label": legend(name, taught),
                              "linestyle": "--" if name == STUDENT else "-", "linewidth": 1.2}
            axes[0].plot(tr.t, np.degrees(dev[:, 2]), **kw)
            axes[1].plot(tr.t, dev[:, 0], **kw)
            v = np.asarray(voltages[t][name])
            axes[2].step(tr.t[:len(v)], v, where="post", **kw)
        for ax, lab in zip(axes, ("φ [deg]", "x [m]", "amplifier voltage [V]"), strict=True):
            ax.set_ylabel(lab)
            ax.set_xlabel("t [s]")
            ax.grid(alpha=0.3)
        axes[0].set_title(title[t], fontsize=9, loc="left")
        axes[0].set_ylim(-100, 100)
        if i == 0:
            axes[0].legend(fontsize=7)
    return save_png(fig, path)


def plot_coverage(points: Mapping[str, tuple[np.ndarray, np.ndarray]], path: Path) -> Path:
    """``points[teacher] = (X (N, 4), saturated (N,) bool)`` of the stage-1 pairs."""
    teachers = list(points)
    fig = new_figure((9.0, 3.6 * len(teachers)))
    for i, t in enumerate(teachers):
        X, sat = points[t]
        for j, (a, b, la, lb, scale) in enumerate((
                (2, 3, "φ [deg]", "φ̇ [deg/s]", 180 / math.pi), (0, 1, "x [m]", "ẋ [m/s]", 1.0))):
            ax = fig.add_subplot(len(teachers), 2, 2 * i + j + 1)
            ax.plot(X[~sat, a] * scale, X[~sat, b] * scale, ".", ms=1.5, color="0.5",
                    label="inside the limits")
            ax.plot(X[sat, a] * scale, X[sat, b] * scale, ".", ms=1.5, color="C3",
                    label="command on the voltage limit")
            ax.set_xlabel(la)
            ax.set_ylabel(lb)
            ax.grid(alpha=0.3)
            ax.set_title(f"{t}: stage-1 pairs ({len(X)})", fontsize=9, loc="left")
            if i == 0 and j == 0:
                ax.legend(fontsize=7, markerscale=6)
    return save_png(fig, path)
