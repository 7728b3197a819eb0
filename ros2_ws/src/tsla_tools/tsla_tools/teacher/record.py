"""Stage 1: record the teacher's episodes into bags.

The teacher is any registered controller (the scenario's ``teachers[i].controller``,
default the MPC). ``graph`` (the default): each episode is one lockstep graph (plant, the
teacher's node, mux, disturbance node, recorder), run until the episode's plant time,
recorded into ``<out>/stage1/<teacher>/<episode>/``; the teacher's node gets the plant's
own parameters it declares (the MPC: ``model.*``, ``actuator.*``, ``rate_hz`` and
``track_limit``) and its scenario parameters. ``offline``: the same episodes on the
offline loop (:func:`tsla_plant.integrate.integrate`, the graph's code path), written
with the project's bag writer on the same topics (``joint_states`` and
``controllers/<controller>/cmd_force`` with matching stamps), for tests and quick studies.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tsla_controllers.base import Controller
from tsla_controllers.mpc import MpcConfig, MpcController
from tsla_plant.config import PlantConfig
from tsla_plant.integrate import Trajectory, integrate
from tsla_tools.errors import ToolError
from tsla_tools.teacher.scenario import DEFAULT_TEACHER, Episode, Teacher, TeacherScenario
from tsla_tools.types import Progress

if TYPE_CHECKING:
    from rclpy.node import Node

    from tsla_msgs_py.formats import ParamValues

Law = MpcConfig | Callable[[], Controller]
"""The teacher's law: an MPC configuration, or a factory of fresh controllers."""
ATTEMPTS = 3
"""Recordings of a graph episode before an incomplete bag is an error."""
ANSWER_GRACE_S = 3.0
"""Longest wait [s, wall] for the teacher's answer to an episode's last sample once that
sample is out, when this tool's reader has not seen it (a writer matched late)."""


def fingerprint(scenario: TeacherScenario, teacher: Teacher, episode: Episode) -> str:
    """What an episode's bag was recorded with (plant, teacher and episode), as JSON text."""
    return json.dumps({"plant": scenario.plant_params(teacher),
                       teacher.controller: scenario.teacher_params(teacher),
                       "episode": {"duration": episode.duration,
                                   "initial": list(episode.initial),
                                   "impulse": dict(episode.impulse),
                                   "noise": dict(episode.noise)}}, sort_keys=True, default=str)


def _stamp_path(bag: Path) -> Path:
    return bag.with_name(bag.name + ".episode.json")


def _counts(bag: Path) -> dict[str, int]:
    """Messages per topic of a bag's ``metadata.yaml`` (empty if unreadable)."""
    from tsla_tools.errors import YamlError
    from tsla_tools.yamlio import load

    try:
        info = load(bag / "metadata.yaml", "bag metadata")
        meta = info.get("rosbag2_bagfile_information") if isinstance(info, dict) else None
        topics = meta.get("topics_with_message_count") if isinstance(meta, dict) else None
        if not isinstance(topics, list):
            return {}
        return {t["topic_metadata"]["name"]: int(t["message_count"]) for t in topics}
    except (YamlError, KeyError, TypeError, ValueError):
        return {}


def complete(bag: Path, episode: Episode, rate_hz: float, stamp: str | None = None,
             controller: str = DEFAULT_TEACHER) -> bool:
    """Whether ``bag`` holds a whole recorded episode: its ``metadata.yaml`` counts at
    least one ``joint_states`` sample and one command of ``controller`` per sample
    ``0 .. N`` of the episode, and, with ``stamp``, it was recorded with that
    :func:`fingerprint`. (A graph run can lose messages on a busy machine;
    :func:`record_graph` records it again.)"""
    if stamp is not None:
        try:
            if _stamp_path(bag).read_text() != stamp:
                return False
        except OSError:
            return False
    counts = _counts(bag)
    need = round(episode.duration * rate_hz) + 1  # samples 0 .. N
    return (counts.get("/joint_states", 0) >= need
            and counts.get("/" + f"controllers/{controller}/cmd_force", 0) >= need)


def fresh_law(law: Law) -> Controller:
    """A fresh controller of ``law``."""
    return MpcController(law) if isinstance(law, MpcConfig) else law()


def offline_episode(plant: PlantConfig, teacher: Law, episode: Episode
                    ) -> tuple[Trajectory, float]:
    """One episode on the offline loop with a fresh teacher; also the command it computes
    from the last sample (the graph's plant publishes that sample, and the teacher answers
    it, before it holds at ``stop_time``)."""
    law = fresh_law(teacher)
    tr = integrate(episode.duration, plant.model, episode.initial_state, law,
                   episode.schedule().value, plant.actuator, rate_hz=plant.rate_hz,
                   substeps=plant.substeps, track_limit=plant.track_limit)
    return tr, law.compute(float(tr.t[-1]), tr.deviation[-1])


def write_episode_bag(path: Path, tr: Trajectory, last_command: float, rate_hz: float,
                      controller: str = DEFAULT_TEACHER) -> Path:
    """A bag of ``tr``: ``joint_states`` per sample and the command computed from it on
    ``controllers/<controller>/cmd_force`` (same stamp), as the graph records them: samples
    ``0 .. N`` (the last one answered with ``last_command``). With non-exact sensors
    (``tr.measured``) ``joint_states`` carries the measurement the law saw and
    ``true_state`` the true state, as a plant with a hardware profile publishes them."""
    from rclpy.serialization import serialize_message

    from tsla_msgs_py.convert import force_to_wrench, state_to_joint_state
    from tsla_msgs_py.topics import JOINT_STATES, TRUE_STATE, controller_cmd_topic
    from tsla_tools.bag import BagWriter

    cmd_topic = "/" + controller_cmd_topic(controller)
    seen = tr.states if tr.measured is None else tr.measured
    with BagWriter(path, compression="zstd") as w:
        w.add_topic("/" + JOINT_STATES, "sensor_msgs/msg/JointState")
        if tr.measured is not None:
            w.add_topic("/" + TRUE_STATE, "sensor_msgs/msg/JointState")
        w.add_topic(cmd_topic, "geometry_msgs/msg/WrenchStamped")
        commands = [*(float(u) for u in tr.commands), float(last_command)]
        for k, u in enumerate(commands):
            ns = round(k * 1_000_000_000 / rate_hz)
            effort = float(tr.applied[k - 1]) if k else 0.0
            w.write("/" + JOINT_STATES,
                    serialize_message(state_to_joint_state(seen[k], ns, effort)), ns, ns)
            if tr.measured is not None:
                w.write("/" + TRUE_STATE, serialize_message(
                    state_to_joint_state(tr.states[k], ns, effort)), ns, ns)
            w.write(cmd_topic, serialize_message(force_to_wrench(u, ns)), ns + 1, ns + 1)
    return path


def _keep(bag: Path, ep: Episode, rate_hz: float, reuse: bool, stamp: str,
          progress: Progress, controller: str) -> bool:
    if reuse and complete(bag, ep, rate_hz, stamp, controller):
        progress(f"    {bag.parent.name}/{ep.name}: kept (complete bag, same setup)")
        return True
    if bag.exists():
        shutil.rmtree(bag)
    _stamp_path(bag).unlink(missing_ok=True)
    return False


def record_offline(out: Path, scenario: TeacherScenario, teacher: Teacher, law: Law,
                   progress: Progress, reuse: bool = False) -> dict[str, Path]:
    """Every episode of ``teacher`` on the offline loop with ``law`` (its teaching
    controller), one bag each (``reuse``: keep the complete bags already there)."""
    plant = PlantConfig.from_flat(scenario.plant_params(teacher))
    bags = {}
    for ep in teacher.episodes:
        bag = out / "stage1" / teacher.name / ep.name
        bags[ep.name] = bag
        stamp = fingerprint(scenario, teacher, ep)
        if _keep(bag, ep, plant.rate_hz, reuse, stamp, progress, teacher.controller):
            continue
        start = time.monotonic()
        tr, last = offline_episode(plant, law, ep)
        if tr.tripped_at is not None:
            progress(f"    note: {teacher.name}/{ep.name} tripped the track limit at "
                     f"t = {tr.tripped_at:.2f} s; its data include the fall")
        write_episode_bag(bag, tr, last, plant.rate_hz, teacher.controller)
        _stamp_path(bag).write_text(stamp)
        progress(f"    {teacher.name}/{ep.name}: {ep.duration:g} s offline in "
                 f"{time.monotonic() - start:.1f} s")
    return bags


def record_graph(out: Path, scenario: TeacherScenario, teacher: Teacher,
                 progress: Progress, reuse: bool = False) -> dict[str, Path]:
    """Every episode of ``teacher`` on a lockstep graph, recorded (module docstring;
    ``reuse``: keep the complete bags already there, so an interrupted run resumes)."""
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from tsla_msgs_py import topics

    own = not rclpy.ok()
    if own:
        from rclpy.signals import SignalHandlerOptions

        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("tsla_teacher")
    sim_ns = [-1, -1]  # the plant's clock, the stamp of the teacher's newest command

    def on_clock(msg: Clock) -> None:
        sim_ns[0] = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)

    node.create_subscription(Clock, "/clock", on_clock,
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))

    def on_command(msg: WrenchStamped) -> None:  # the teacher's answer to the last sample
        sim_ns[1] = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)

    node.create_subscription(WrenchStamped, topics.controller_cmd_topic(teacher.controller),
                             on_command, QoSProfile(depth=10,
                                                    reliability=ReliabilityPolicy.RELIABLE))
    bags = {}
    try:
        for ep in teacher.episodes:
            bag = out / "stage1" / teacher.name / ep.name
            bags[ep.name] = bag
            stamp = fingerprint(scenario, teacher, ep)
            if _keep(bag, ep, scenario.rate_hz, reuse, stamp, progress, teacher.controller):
                continue
            for attempt in range(1, ATTEMPTS + 1):
                sim_ns[:] = [-1, -1]
                wall = _graph_episode(node, sim_ns, out, scenario, teacher, ep, bag, progress)
                if complete(bag, ep, scenario.rate_hz, controller=teacher.controller):
                    break
                counts = _counts(bag)
                if attempt == ATTEMPTS:
                    raise ToolError(f"{bag}: the recorder kept {counts} of the "
                                    f"{round(ep.duration * scenario.rate_hz) + 1} samples "
                                    f"in each of {ATTEMPTS} attempts; logs in {out / 'logs'}")
                progress(f"    {teacher.name}/{ep.name}: the bag is incomplete ({counts}); "
                         "recording it again")
                shutil.rmtree(bag)
            _stamp_path(bag).write_text(stamp)
            progress(f"    {teacher.name}/{ep.name}: {ep.duration:g} s on the lockstep graph "
                     f"in {wall:.1f} s")
    finally:
        node.destroy_node()
        if own:
            rclpy.try_shutdown()
    return bags


def _graph_episode(node: Node, sim_ns: list[int], out: Path, scenario: TeacherScenario,
                   teacher: Teacher, ep: Episode, bag: Path, progress: Progress) -> float:
    from tsla_tools.launch.graph import Graph, GraphSpec, recorder_problem, wait_until

    plant = {**scenario.plant_params(teacher), "initial_state": list(ep.initial_state),
             "stop_time": float(ep.duration)}
    label = f"{teacher.name}_{ep.name}"
    name = teacher.controller
    spec = GraphSpec(mode="lockstep", controllers=[name], active=name,
                     node_params={"plant": plant, name: _node_params(scenario, teacher),
                                  "disturbance": ep.node_params(),
                                  "mux": {"fallback": name}},
                     record=str(bag), log_dir=str(out / "logs" / label))
    bag.parent.mkdir(parents=True, exist_ok=True)
    graph = Graph(spec)
    start = time.monotonic()
    graph.start()
    last = start
    try:
        last_out = [math.inf]  # wall time the last sample was seen

        def reached() -> bool:
            # the last sample is out and the teacher has answered it, so the recorder has
            # the command of every sample when the graph stops; an answer this reader did
            # not see (it matched the teacher's writer late) is waited for ANSWER_GRACE_S
            if sim_ns[0] < ep.duration * 1e9:
                return False
            last_out[0] = min(last_out[0], time.monotonic())
            return (sim_ns[1] >= sim_ns[0]
                    or time.monotonic() - last_out[0] >= ANSWER_GRACE_S)

        deadline = start + 90 + 30 * ep.duration
        while not reached():
            wait_until(reached, 1.0, node, graph, poll=0.05)
            now = time.monotonic()
            if now > deadline:
                raise ToolError(f"{label}: the graph did not reach t={ep.duration:g} s in "
                                f"{now - start:.0f} s; logs in {graph.log_dir}")
            if now - last >= 5.0:
                last = now
                progress(f"      {label}: t = {max(sim_ns[0], 0) * 1e-9:5.1f} / "
                         f"{ep.duration:g} s")
    finally:
        codes = graph.stop()
    problem = recorder_problem(codes.get("recorder"), bag)
    if problem is not None:
        raise ToolError(f"{label}: {problem}; logs in {graph.log_dir}")
    return time.monotonic() - start


def _node_params(scenario: TeacherScenario, teacher: Teacher) -> ParamValues:
    """The teacher node's parameters: the scenario's, with the design model (``model.*``)
    and a ``sample_time`` the plant's, as the offline loop designs it."""
    from tsla_controllers import registry

    params: ParamValues = dict(scenario.teacher_params(teacher))
    plant = PlantConfig.from_flat(dict(scenario.plant_params(teacher)))
    model = plant.model.to_dict()
    for p in registry.get(teacher.controller).params:
        field = p.name.removeprefix("model.")
        if p.name.startswith("model.") and field in model:
            params.setdefault(p.name, model[field])
        elif p.name == "sample_time":
            params.setdefault(p.name, 1.0 / plant.rate_hz)
    return params


def graph_check(bag: Path, plant: PlantConfig, law: Law, episode: Episode,
                controller: str = DEFAULT_TEACHER) -> float:
    """Largest difference between a graph-recorded episode and the offline loop's, over
    every (deviation state, teacher command) pair: ``max(|Δx|, |Δu|)`` [SI units]."""
    import tempfile

    from tsla_tools.training.data import load_bags

    tr, last = offline_episode(plant, law, episode)
    with tempfile.TemporaryDirectory(prefix="tsla-teacher-") as tmp:
        ref = load_bags([str(write_episode_bag(Path(tmp) / "ref", tr, last, plant.rate_hz,
                                               controller))], teacher=controller)
    got = load_bags([str(bag)], teacher=controller)
    if got.n != ref.n:
        return math.inf
    return float(max(np.max(np.abs(got.X - ref.X)), np.max(np.abs(got.y - ref.y))))
