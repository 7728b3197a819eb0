"""Response metrics of a recorded run: bag -> arrays -> :func:`.metrics.compute_metrics`.

Works for any rosbag2 MCAP bag holding ``sensor_msgs/JointState`` on ``joint_states``
(recorded by this project or elsewhere). What is read:

- ``joint_states`` (required): the time base ``t`` [s] = plant time: ``header.stamp``
  (lockstep: sim time from 0), or the time since the held sample 0 the clock started from
  when the stamps are on the system clock (realtime: :func:`tsla_msgs_py.plant_time.
  run_origin_ns`; the earlier re-sends of that sample count as ``duplicates``),
  the measured state ``[x, xdot, theta, thetadot]`` and ``effort[cart]``, the force the
  actuator applied on the cart over the tick that *ended* at that sample. Samples are
  sorted by stamp; a repeated stamp keeps its first sample (counted in ``duplicates``).
- ``true_state`` (optional): the exact simulated state, same stamps, which a plant with
  a hardware profile (``ip02``: encoder counts, filtered velocities, delay) publishes
  beside the measurement on ``joint_states``. **When the bag has it, the state of the run
  (and of every metric) is the true state** (``state_source = "true_state"``; the
  measurement stays available as ``Run.measured``); the samples are the stamps present on
  both topics. ``load_run(bag, state="joint_states")`` reads the measurement instead.
- ``cmd_force`` (optional): the commanded force, paired with ``joint_states`` by stamp
  (the command's ``header.stamp`` is the stamp of the sample it was computed from).
- ``disturbance`` (optional): ``force.x`` [N] on the cart and ``torque.z`` [N m] on the
  pole hinge, by stamp.
- ``diagnostics`` (optional): the plant's ``DiagnosticStatus`` key ``tripped``.

**u source** (the ``u`` handed to :func:`compute_metrics`): by default ``"applied"``,
the force the actuator really applied in response to sample k, i.e. ``effort`` of
sample k+1 (zero-order hold over ``[t_k, t_k+1)``); the last sample repeats the one
before. ``u_source="command"`` uses ``cmd_force`` paired by stamp instead (missing
pairs are filled with the previous command, 0 before the first one).

**t0 rule**: the onset of the first non-zero disturbance sample in the bag (its stamp);
without a ``disturbance`` topic, or if it is zero throughout, the first ``joint_states``
stamp (0 in plant time). ``t0`` and ``window`` passed explicitly win. Times are plant
time (the stamp, less the first sample's for realtime bags), never the bag's log times.

A truncated bag (recording interrupted) is read up to its last complete chunk; the run
carries ``truncated=True`` and ``error``, and the metrics are computed on what was read.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tsla_msgs_py.plant_time import run_origin_ns
from tsla_msgs_py.types import FloatArray
from tsla_tools.analysis.metrics import measure, time_to_upright
from tsla_tools.analysis.records import STATE_SOURCES, U_SOURCES, MetricOptions, RunMetrics
from tsla_tools.bag.reader import BagMessage, BagReader
from tsla_tools.errors import BagError

STATE_CHOICES = ("auto", *STATE_SOURCES)
"""``state=`` of :func:`load_run`: ``auto`` (true_state when recorded) or a topic."""


@dataclass
class Disturbance:
    """Disturbance samples by stamp: ``t`` [s], cart ``force`` [N], hinge ``torque`` [N m]."""

    t: FloatArray
    force: FloatArray
    torque: FloatArray

    def onset(self) -> float | None:
        """Stamp [s] of the first non-zero sample (force or torque), None if all zero."""
        nz = np.flatnonzero((self.force != 0.0) | (self.torque != 0.0))
        return float(self.t[int(nz[0])]) if nz.size else None


@dataclass
class Run:
    """One recorded run as arrays (see the module docstring for every convention)."""

    path: Path
    t: FloatArray  # (N,) joint_states stamps [s]
    states: FloatArray  # (N, 4) [x, xdot, theta, thetadot] from state_source
    dev: FloatArray  # (N, 4) deviation [x, xdot, phi, phidot], phi = wrap(theta - pi)
    effort: FloatArray  # (N,) joint_states effort[cart]: force over the tick ending at t[k]
    u_applied: FloatArray  # (N,) effort[k + 1]: force applied in response to sample k
    u_cmd: FloatArray | None = None  # (N,) cmd_force paired by stamp, if recorded
    disturbance: Disturbance | None = None
    truncated: bool = False
    error: str | None = None
    tripped: bool = False
    tripped_at: float | None = None
    duplicates: int = 0
    topics: dict[str, str] = field(default_factory=dict)
    state_source: str = "joint_states"  # or "true_state" (then measured = joint_states)
    measured: FloatArray | None = None  # (N, 4) joint_states when state_source is true_state

    @property
    def n(self) -> int:
        return int(self.t.size)

    def u(self, source: str = "applied") -> FloatArray:
        """The command series for the metrics (``"applied"`` or ``"command"``)."""
        if source == "applied":
            return self.u_applied
        if source == "command":
            if self.u_cmd is None:
                raise BagError(f"{self.path}: no cmd_force topic; use u_source='applied'")
            return self.u_cmd
        raise BagError(f"u_source={source!r} is invalid: use one of {U_SOURCES}")

    def default_t0(self) -> float:
        """The t0 rule: first non-zero disturbance stamp, else the first sample's stamp."""
        onset = self.disturbance.onset() if self.disturbance is not None else None
        if onset is not None:
            return onset
        return float(self.t[0]) if self.n else 0.0

    def diverged_at(self, limit_deg: float = 90.0) -> float | None:
        """First stamp where |phi| exceeds ``limit_deg`` or a value is non-finite."""
        bad = ~np.isfinite(self.dev).all(axis=1)
        bad |= np.abs(np.nan_to_num(self.dev[:, 2], nan=np.inf)) > math.radians(limit_deg)
        idx = np.flatnonzero(bad)
        return float(self.t[int(idx[0])]) if idx.size else None


def _pick_topic(topics: dict[str, str], name: str, type_name: str) -> str | None:
    """``/name`` if recorded, else the shortest topic of that type ending in ``/name``."""
    if f"/{name}" in topics:
        return f"/{name}"
    cands = [t for t, ty in topics.items() if t.endswith("/" + name) and ty == type_name
             and "/controllers/" not in t]
    return min(cands, key=len) if cands else None


def _wrap(a: FloatArray) -> FloatArray:
    """Wrap to (-pi, pi] like ``tsla_plant.dynamics.wrap_angle``."""
    w = np.mod(a + math.pi, 2.0 * math.pi) - math.pi
    return np.where(w == -math.pi, math.pi, w)


def _diag_tripped(msg: object) -> bool:
    for status in getattr(msg, "status", []):
        for kv in getattr(status, "values", []):
            if kv.key == "tripped" and str(kv.value).strip().lower() in ("true", "1", "yes"):
                return True
    return False


def _joint_states(msgs: list[BagMessage]) -> tuple[dict[int, tuple[FloatArray, float]], int]:
    """``stamp -> (state, effort[cart])`` of JointState messages (first per stamp), and
    the number of repeated stamps dropped."""
    from tsla_msgs_py.convert import joint_state_to_state

    samples: dict[int, tuple[FloatArray, float]] = {}
    dups = 0
    for m in msgs:
        try:
            state, force, ns = joint_state_to_state(m.msg)
        except (ValueError, TypeError, RuntimeError):
            continue
        if ns in samples:
            dups += 1
            continue
        samples[ns] = (state, force)
    return samples, dups


def load_run(bag_dir: str | os.PathLike[str], state: str = "auto") -> Run:
    """Read a bag directory (or ``.mcap`` file) into a :class:`Run`.

    ``state``: ``"auto"`` (``true_state`` when the bag has it, else ``joint_states``),
    ``"joint_states"`` (the measurement) or ``"true_state"`` (required then).

    Raises
    ------
    BagError
        The path is not a bag, it holds no readable ``joint_states`` sample, or
        ``state="true_state"`` and it holds no ``true_state``.
    """
    from tsla_msgs_py.convert import stamp_to_ns, wrench_to_disturbance
    from tsla_msgs_py.topics import (
        TRUE_STATE,
        TYPE_DIAGNOSTIC_ARRAY,
        TYPE_JOINT_STATE,
        TYPE_WRENCH_STAMPED,
    )

    if state not in STATE_CHOICES:
        raise BagError(f"state={state!r} is invalid: use one of {list(STATE_CHOICES)}")
    reader = BagReader(bag_dir)
    raw: dict[str, list[BagMessage]] = {}
    types: dict[str, str] = {}
    for m in reader.messages():
        types.setdefault(m.topic, m.type)
        raw.setdefault(m.topic, []).append(m)
    truncated, error = reader.truncated, reader.error
    js_topic = _pick_topic(types, "joint_states", TYPE_JOINT_STATE)
    if js_topic is None:
        cands = [t for t, ty in types.items() if ty == TYPE_JOINT_STATE
                 and not t.endswith("/" + TRUE_STATE)]
        js_topic = cands[0] if len(cands) == 1 else None
    if js_topic is None:
        extra = f" ({error})" if error else ""
        raise BagError(f"{bag_dir}: no joint_states messages{extra}; topics: "
                       f"{sorted(types) or 'none'}")

    samples, dups = _joint_states(raw[js_topic])
    if not samples:
        raise BagError(f"{bag_dir}: joint_states holds no valid sample")
    true_topic = (None if state == "joint_states"
                  else _pick_topic(types, TRUE_STATE, TYPE_JOINT_STATE))
    truth = _joint_states(raw[true_topic])[0] if true_topic is not None else {}
    if state == "true_state" and not truth:
        raise BagError(f"{bag_dir}: no true_state messages (the plant publishes them only "
                       "with a hardware profile); use state='joint_states' or 'auto'")
    stamps = sorted(set(samples) & set(truth)) if truth else sorted(samples)
    if not stamps:
        raise BagError(f"{bag_dir}: joint_states and true_state share no stamp")
    origin = run_origin_ns(stamps)  # realtime stamps are epoch: t from the clock's start
    held = sum(1 for s in stamps if s < origin)  # re-sends of the held sample 0
    stamps, dups = stamps[held:], dups + held
    t = np.array([s - origin for s in stamps], dtype=float) / 1e9
    measured = np.array([samples[s][0] for s in stamps], dtype=float).reshape(-1, 4)
    states = (np.array([truth[s][0] for s in stamps], dtype=float).reshape(-1, 4) if truth
              else measured)
    effort_raw = np.array([samples[s][1] for s in stamps], dtype=float)
    effort: FloatArray = np.where(np.isfinite(effort_raw), effort_raw, 0.0)
    u_applied = np.append(effort[1:], effort[-1]) if effort.size > 1 else effort.copy()
    dev = states.copy()
    dev[:, 2] = _wrap(states[:, 2] - math.pi)

    u_cmd = None
    cmd_topic = _pick_topic(types, "cmd_force", TYPE_WRENCH_STAMPED)
    if cmd_topic is not None:
        cmds: dict[int, float] = {}
        for m in raw[cmd_topic]:
            try:
                cmds.setdefault(stamp_to_ns(m.msg.header.stamp), float(m.msg.wrench.force.x))
            except (ValueError, TypeError, RuntimeError):
                continue
        last = 0.0
        vals = []
        for s in stamps:
            last = cmds.get(s, last)
            vals.append(last)
        u_cmd = np.array(vals, dtype=float)

    disturbance = None
    dist_topic = _pick_topic(types, "disturbance", TYPE_WRENCH_STAMPED)
    if dist_topic is not None:
        rows: dict[int, tuple[float, float]] = {}
        for m in raw[dist_topic]:
            try:
                f, tq, ns = wrench_to_disturbance(m.msg)
            except (ValueError, TypeError, RuntimeError):
                continue
            rows.setdefault(ns, (f, tq))
        if rows:
            ds = sorted(rows)
            disturbance = Disturbance(t=np.array([s - origin for s in ds], dtype=float) / 1e9,
                                      force=np.array([rows[s][0] for s in ds]),
                                      torque=np.array([rows[s][1] for s in ds]))

    tripped, tripped_at = False, None
    diag_topic = _pick_topic(types, "diagnostics", TYPE_DIAGNOSTIC_ARRAY)
    if diag_topic is not None:
        for m in raw[diag_topic]:
            try:
                msg = m.msg
            except (ValueError, TypeError, RuntimeError):
                continue
            if _diag_tripped(msg):
                tripped = True
                tripped_at = (stamp_to_ns(msg.header.stamp) - origin) / 1e9
                break

    return Run(path=Path(bag_dir), t=t, states=states, dev=dev, effort=effort,
               u_applied=u_applied, u_cmd=u_cmd, disturbance=disturbance,
               truncated=truncated, error=error, tripped=tripped, tripped_at=tripped_at,
               duplicates=dups, topics=types,
               state_source="true_state" if truth else "joint_states",
               measured=measured if truth else None)


def run_metrics(run: Run, options: MetricOptions | None = None, t0: float | None = None, *,
                tripped: bool | None = None,
                upright_band_deg: float | None = None) -> RunMetrics:
    """The metrics of a run: :meth:`MetricOptions.compute` on its arrays, and the bag facts.

    ``t0`` defaults to :meth:`Run.default_t0`; ``tripped`` comes from the bag's plant
    diagnostics unless given; ``options`` (default :class:`MetricOptions`) choose the
    window, the command series (``u_source``) and the metric parameters;
    ``upright_band_deg`` [deg], if given, adds ``time_to_upright_s`` over the whole run
    (:func:`~tsla_tools.analysis.metrics.time_to_upright`).
    """
    opts = MetricOptions() if options is None else options
    start = run.default_t0() if t0 is None else float(t0)
    trip = run.tripped if tripped is None else tripped
    response = measure(opts, run.t, run.dev, run.u(opts.u_source), start, tripped=trip)
    upright = None
    if upright_band_deg is not None:
        upright = time_to_upright(run.t, run.dev[:, 2], upright_band_deg, tripped=trip)
    return RunMetrics(response, truncated=bool(run.truncated), tripped_at_s=run.tripped_at,
                      u_source=opts.u_source, duplicates=float(run.duplicates),
                      state_source=run.state_source, time_to_upright_s=upright)


def bag_metrics(bag_dir: str | os.PathLike[str], options: MetricOptions | None = None,
                t0: float | None = None) -> RunMetrics:
    """``run_metrics(load_run(bag_dir), options, t0)``."""
    return run_metrics(load_run(bag_dir), options, t0)
