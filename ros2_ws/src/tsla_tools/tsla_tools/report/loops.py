"""The linear loops' stability margins and the loop's effective delay, for the report.

- :func:`margins_record`: python-control's margins (:mod:`tsla_tools.analysis.margins`)
  of the scenario's linear loops at its control rate: LQR (its node's gain K on the
  linearised plant, :func:`tsla_plant.linear.linear_model`) and PI/PID (their nodes'
  gains on ``Phi(s)/U(s)``, :func:`tsla_plant.linear.transfer_functions`), each broken at
  the plant input (the force), in continuous time;
- :func:`measure_delay`: the delay between a sample and the force that answers it,
  measured in a bag (:class:`LoopDelay`);
- :func:`margins_section`: the report's table.

**The effective delay of the loop.** In lockstep the plant publishes sample k at
``t_k``, waits for the command stamped k (``tsla_plant.loop.PlantLoop``), then integrates
``[t_k, t_k+1]`` holding the command of ``command_delay`` ticks before (zero-order hold).
So the command answering sample k is computed from it at no plant time (its stamp is
``t_k`` and the recorder logs it at ``t_k``), and takes effect over the tick after it,
``command_delay`` ticks later. The hold itself delays a sampled signal by half a tick on
average (its phase lag at ω is ω T/2, the lag of a delay of T/2). The loop's effective
delay is therefore ``d + 1/2`` ticks, with ``d`` the shift between the command of sample
k and the tick it is applied over: :func:`measure_delay` finds ``d`` as the shift that
matches the applied force (``effort`` of sample k+1+d, the force over
``[t_k+d, t_k+d+1]``) best to the command stamped k, which counts the command delay and
any tick a command arrives late (realtime) alike, and reads the command's log time after
its sample's (0 in lockstep: the computation takes no plant time).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tsla_controllers.node_specs import LINEAR_LOOPS
from tsla_msgs_py.formats import JsonObject
from tsla_tools.analysis.bag_metrics import Run, load_run
from tsla_tools.analysis.margins import LoopMargins, loop_margins
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.report.fmt import fmt, table

LINEAR: tuple[str, ...] = tuple(LINEAR_LOOPS)
"""The controllers whose law is a linear loop (:data:`tsla_controllers.node_specs.
LINEAR_LOOPS`)."""
MAX_SHIFT = 10
"""Largest command delay :func:`measure_delay` looks for [ticks]."""
ZOH_TICKS = 0.5
"""The equivalent delay of the zero-order hold [ticks]."""
LOOP_TEXT: dict[str, str] = LINEAR_LOOPS
"""Each linear loop in words."""


@dataclass(frozen=True)
class MarginRow:
    """One linear loop: the controller, what its loop is, its margins."""

    controller: str
    loop: str
    margins: LoopMargins

    def to_dict(self) -> JsonObject:
        return {"controller": self.controller, "loop": self.loop,
                "margins": self.margins.to_dict()}

    @classmethod
    def read(cls, f: Fields) -> MarginRow:
        out = cls(f.str_("controller"), f.str_("loop"), LoopMargins.read(f.obj("margins")))
        f.done()
        return out


@dataclass(frozen=True)
class LoopDelay:
    """The effective delay of a loop, measured in one bag (module docstring).

    ``where``: which runs (``ideal``, a profile); ``commands``: commands read;
    ``answered``: of them, stamped with a sample of the bag; ``log_lag_ticks``: the
    largest log time of a command after its sample's [ticks]; ``command_shift_ticks``:
    the shift d matching ``effort[k+1+d]`` to the command of sample k; ``rms_mismatch_n``:
    the RMS of that match [N] (0 for the ideal actuator); ``effective_ticks`` =
    ``command_shift_ticks + 1/2`` (the zero-order hold's half tick).
    """

    where: str
    bag: str
    commands: int
    answered: int
    log_lag_ticks: float
    command_shift_ticks: int
    rms_mismatch_n: float
    effective_ticks: float

    def to_dict(self) -> JsonObject:
        return {"where": self.where, "bag": self.bag, "commands": self.commands,
                "answered": self.answered, "log_lag_ticks": self.log_lag_ticks,
                "command_shift_ticks": self.command_shift_ticks,
                "rms_mismatch_n": self.rms_mismatch_n, "effective_ticks": self.effective_ticks}

    @classmethod
    def read(cls, f: Fields) -> LoopDelay:
        out = cls(f.str_("where"), f.str_("bag"), f.int_("commands"), f.int_("answered"),
                  f.float_("log_lag_ticks"), f.int_("command_shift_ticks"),
                  f.float_("rms_mismatch_n"), f.float_("effective_ticks"))
        f.done()
        return out


@dataclass(frozen=True)
class MarginsRecord:
    """The margins of the scenario's linear loops and the delays measured in its bags."""

    rate_hz: float
    rows: tuple[MarginRow, ...]
    delays: tuple[LoopDelay, ...]

    def to_dict(self) -> JsonObject:
        return {"rate_hz": self.rate_hz, "rows": [r.to_dict() for r in self.rows],
                "delays": [d.to_dict() for d in self.delays]}

    @classmethod
    def from_dict(cls, data: object, source: str = "<margins>") -> MarginsRecord:
        f = Fields(data, "margins", source)
        out = cls(f.float_("rate_hz"), tuple(MarginRow.read(r) for r in f.objs("rows")),
                  tuple(LoopDelay.read(d) for d in f.objs("delays")))
        f.done()
        return out


def measure_delay(bag_dir: str | os.PathLike[str], rate_hz: float, where: str,
                  run: Run | None = None, bag: str | None = None) -> LoopDelay | None:
    """The effective delay in one bag (module docstring); None without ``cmd_force``.

    ``run``: the bag already read (:func:`load_run`); ``bag``: its name in the record.
    """
    from tsla_msgs_py.convert import stamp_to_ns
    from tsla_msgs_py.topics import CMD_FORCE, JOINT_STATES
    from tsla_tools.bag.reader import BagReader

    samples: dict[int, int] = {}
    commands: list[tuple[int, int]] = []
    for m in BagReader(bag_dir).messages([JOINT_STATES, CMD_FORCE]):
        try:
            stamp = stamp_to_ns(m.msg.header.stamp)
        except (ValueError, TypeError, RuntimeError):
            continue
        if m.topic.endswith(JOINT_STATES):
            samples.setdefault(stamp, m.log_time_ns)
        else:
            commands.append((stamp, m.log_time_ns))
    if not commands or not samples:
        return None
    lags = [(log - samples[s]) * rate_hz / 1e9 for s, log in commands if s in samples]
    r = load_run(bag_dir) if run is None else run
    if r.u_cmd is None or r.n < MAX_SHIFT + 3:
        return None
    best = min(range(MAX_SHIFT + 1), key=lambda d: _mismatch(r, d))
    lag = max(lags) if lags else math.nan
    return LoopDelay(where, Path(bag_dir).as_posix() if bag is None else bag, len(commands),
                     len(lags), lag, best, _mismatch(r, best),
                     best + ZOH_TICKS)


def _mismatch(run: Run, shift: int) -> float:
    """RMS [N] of ``effort[k+1+shift] - u_cmd[k]`` over the samples both exist for."""
    assert run.u_cmd is not None
    n = run.n - 1 - shift
    d = run.effort[1 + shift:1 + shift + n] - run.u_cmd[:n]
    return float(np.sqrt(np.mean(d ** 2))) if n > 0 else math.inf


def linear_rows(controllers: Sequence[str], plant: Mapping[str, object],
                rate_hz: float) -> tuple[MarginRow, ...]:
    """The margins of each linear loop among ``controllers``, with their nodes' gains,
    on the linear model of ``plant`` (flat parameters)."""
    from tsla_controllers.lqr import LqrController
    from tsla_controllers.pid import PidController
    from tsla_plant.config import PlantConfig
    from tsla_plant.linear import linear_model, transfer_functions
    from tsla_tools.analysis.margins import lqr_loop, pid_loop
    from tsla_tools.experiment.offline import node_law

    params = PlantConfig.from_flat(dict(plant)).model
    rows = []
    for c in controllers:
        if c not in LINEAR:
            continue
        law = node_law(c)
        if isinstance(law, LqrController):
            lm = linear_model(params)
            loop = lqr_loop(lm.A, lm.B, np.asarray(law.K, dtype=float))
        elif isinstance(law, PidController):
            tf = transfer_functions(params)["theta"]
            loop = pid_loop(law.kp, law.ki, law.kd, law.n, tf.num, tf.den)
        else:
            continue
        rows.append(MarginRow(c, LOOP_TEXT[c], loop_margins(loop, rate_hz)))
    return tuple(rows)


def margins_record(root: Path, controllers: Sequence[str], plant: Mapping[str, object],
                   rate_hz: float, bags: Sequence[tuple[str, str]],
                   loaded: Mapping[str, Run] | None = None) -> MarginsRecord | None:
    """The margins of the linear loops among ``controllers`` and the delays of ``bags``
    (``(where, bag relative to root)``: the first of each ``where`` with a command is
    measured). None without a linear loop."""
    rows = linear_rows(controllers, plant, rate_hz)
    if not rows:
        return None
    delays: list[LoopDelay] = []
    for where, rel in bags:
        if any(d.where == where for d in delays):
            continue
        d = measure_delay(root / rel, rate_hz, where, (loaded or {}).get(rel), rel)
        if d is not None:
            delays.append(d)
    return MarginsRecord(float(rate_hz), rows, tuple(delays))


def _gains(m: LoopMargins) -> str:
    low = "0" if m.gain_margin_low == 0 else fmt(m.gain_margin_low)
    return f"{low} to {fmt(m.gain_margin_high)}"


def margins_section(rec: MarginsRecord, label: Mapping[str, str]) -> list[str]:
    """The table of the loops' margins, the effective delays beside it, and how to read
    them (``label``: controller -> display name)."""
    rate = f"{rec.rate_hz:g}"
    delays = ", ".join(f"{fmt(d.effective_ticks, 1)} ticks on `{d.where}`" for d in rec.delays)
    lines = ["## Stability margins of the linear loops", "",
             "Each loop broken at the plant input (the force on the cart), on the linearised "
             "plant, in continuous time (python-control's `stability_margins`). Gain range: "
             "the factors on the loop gain at the phase crossovers, between which the closed "
             "loop stays stable (the open loop has an unstable pole, so there is a lower "
             "limit). Phase margin at the gain crossover ωc. Delay margin: the smallest pure "
             "delay that destabilises the loop, PM [rad] / ωc, in seconds and in ticks at "
             f"{rate} Hz. A loop whose closed-loop poles are not all in the left half-plane "
             "is reported as unstable, without margins.", ""]
    body = []
    for r in rec.rows:
        m = r.margins
        name = label.get(r.controller, r.controller)
        if not m.closed_loop_stable:
            body.append([name, r.loop, f"closed loop unstable (rightmost pole "
                         f"{fmt(m.max_real_pole)} 1/s)", "—", "—", "—", "—"])
            continue
        body.append([name, r.loop, "stable", _gains(m),
                     f"{fmt(m.phase_margin_deg)} at {fmt(m.crossover_rad_s)}",
                     fmt(m.delay_margin_s), fmt(m.delay_margin_ticks)])
    lines += table(["controller", "loop", "closed loop", "gain range [-]",
                    "phase margin [deg] at ωc [rad/s]", "delay margin [s]",
                    f"delay margin [ticks at {rate} Hz]"], body)
    lines.append("")
    if rec.delays:
        lines += [f"The loop's effective delay, measured in the bags: {delays}. In lockstep "
                  "the plant waits for the command stamped with its sample, so the command "
                  "for sample k is computed at no plant time (its log time is its sample's: "
                  "the largest lag below) and is applied over the tick k → k+1, or later by "
                  "the command delay of the plant's I/O: the command shift, the shift that "
                  "matches the applied force (`effort` of the next sample) best to the "
                  "command. The zero-order hold adds half a tick (its phase lag ωT/2). "
                  "Effective delay = command shift + ½ tick; a loop tolerates delays up to "
                  "its delay margin.", ""]
        lines += table(["runs", "bag", "commands (stamped with a sample)",
                        "log-time lag [ticks]", "command shift [ticks]",
                        "RMS mismatch of the shift [N]", "effective delay [ticks]"],
                       [[f"`{d.where}`", f"`{d.bag}`", f"{fmt(d.commands)} ({fmt(d.answered)})",
                         fmt(d.log_lag_ticks), fmt(d.command_shift_ticks),
                         fmt(d.rms_mismatch_n), fmt(d.effective_ticks, 1)] for d in rec.delays])
        lines.append("")
        lines += [f"- {line}" for line in _verdicts(rec, label)] + [""]
    return lines


def _verdicts(rec: MarginsRecord, label: Mapping[str, str]) -> list[str]:
    """Each stable loop's delay margin against each measured effective delay."""
    out = []
    for r in rec.rows:
        dm = r.margins.delay_margin_ticks
        if dm is None:
            continue
        parts = [f"{fmt(d.effective_ticks, 1)} ticks on `{d.where}` "
                 + ("(within it)" if d.effective_ticks < dm else "(beyond it: unstable)")
                 for d in rec.delays]
        out.append(f"{label.get(r.controller, r.controller)}: delay margin {fmt(dm)} ticks "
                   f"against an effective delay of " + ", ".join(parts) + ".")
    return out
