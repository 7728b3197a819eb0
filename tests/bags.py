"""Synthetic bags for the offline tools' tests (written with our BagWriter).

``write_run_bag``: a recorded run (joint_states + optional cmd_force, disturbance and plant
diagnostics); ``write_teacher_bag``: joint_states and a teacher's commands paired by stamp,
as the trainer reads them; ``truncate_mcap``: cut a bag's file to simulate an interrupted
recording. Payloads are serialised with rclpy's ``serialize_message``. Import it like
``helpers``: ``from bags import write_run_bag`` (the conftest puts ``tests/`` on the path).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tsla_tools.bag import BagWriter

DT = 0.01
"""Sample period [s] of :func:`write_run_bag` stamps (100 Hz)."""


def write_run_bag(path: Path, t: np.ndarray, states: np.ndarray, effort: np.ndarray, *,
                  disturbance: Sequence[tuple[float, float, float]] | None = None,
                  cmd: np.ndarray | None = None, tripped_at: float | None = None,
                  diag_period: float = 1.0, stamp_offset_ns: int = 0,
                  chunk_size: int | None = None) -> Path:
    """A bag with joint_states (+ cmd_force, disturbance, diagnostics when given).

    ``disturbance`` holds ``(t, force, torque)`` rows on the :data:`DT` grid; with
    ``tripped_at`` the plant diagnostics say ``tripped`` from then on, every
    ``diag_period`` seconds.
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import (
        disturbance_to_wrench,
        force_to_wrench,
        ns_to_stamp,
        state_to_joint_state,
    )

    kw = {} if chunk_size is None else {"chunk_size": chunk_size}
    with BagWriter(path, compression="none", **kw) as w:
        w.add_topic("joint_states", "sensor_msgs/msg/JointState")
        if cmd is not None:
            w.add_topic("cmd_force", "geometry_msgs/msg/WrenchStamped")
        if disturbance is not None:
            w.add_topic("disturbance", "geometry_msgs/msg/WrenchStamped")
        if tripped_at is not None:
            w.add_topic("diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        next_diag = 0.0
        dist = {round(td / DT): (f, tq) for td, f, tq in (disturbance or [])}
        for k, tk in enumerate(t):
            ns = round(tk * 1e9) + stamp_offset_ns
            log = ns + 1000
            w.write("/joint_states", serialize_message(
                state_to_joint_state(states[k], ns, float(effort[k]))), log, log)
            if k in dist:
                f, tq = dist[k]
                w.write("/disturbance", serialize_message(disturbance_to_wrench(f, tq, ns)),
                        log + 1, log + 1)
            if cmd is not None:
                w.write("/cmd_force", serialize_message(force_to_wrench(float(cmd[k]), ns)),
                        log + 2, log + 2)
            if tripped_at is not None and tk >= next_diag:
                next_diag += diag_period
                status = DiagnosticStatus(name="tsla/plant", hardware_id="cart-pole")
                status.values = [KeyValue(key="tripped", value=str(bool(tk >= tripped_at)))]
                arr = DiagnosticArray(status=[status])
                arr.header.stamp = ns_to_stamp(ns)
                w.write("/diagnostics", serialize_message(arr), log + 3, log + 3)
    return path


def write_teacher_bag(directory: Path, states: np.ndarray, commands: np.ndarray, *,
                      teacher: str = "lqr", period_ns: int = 5_000_000,
                      chunk_size: int | None = None) -> Path:
    """joint_states (measured ``states``) and ``controllers/<teacher>/cmd_force`` with the
    same stamps (``k * period_ns``), as a recorded stage-1 run."""
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import force_to_wrench, state_to_joint_state

    kw = {} if chunk_size is None else {"chunk_size": chunk_size}
    with BagWriter(directory, **kw) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.add_topic(f"/controllers/{teacher}/cmd_force", "geometry_msgs/msg/WrenchStamped")
        for k, (s, f) in enumerate(zip(states, commands, strict=True)):
            ns = k * period_ns
            w.write("/joint_states", serialize_message(state_to_joint_state(s, ns, 0.0)), ns)
            w.write(f"/controllers/{teacher}/cmd_force",
                    serialize_message(force_to_wrench(float(f), ns)), ns + 100_000)
    return directory


def truncate_mcap(bag: Path, fraction: float = 0.6) -> None:
    """Cut the bag's ``.mcap`` file to ``fraction`` of its size (an interrupted recording)."""
    mcap = next(bag.glob("*.mcap"))
    size = mcap.stat().st_size
    with open(mcap, "r+b") as fh:
        fh.truncate(int(size * fraction))
