"""A test run of the experiment on the offline core, as the lockstep graph would run it.

:func:`simulate_run` takes what :meth:`.lockstep.Runner.run` takes (the plant's flat
parameters, a controller name, the disturbance node's parameters, a duration) and runs it
on :func:`tsla_plant.integrate.integrate` instead of the ROS graph:

- the plant: :meth:`tsla_plant.config.PlantConfig.from_flat` of the same flat parameters
  (hardware profile, sensors, command delay, actuator and dry friction included);
- the controller: the law the node builds (its registry record's factory,
  :func:`node_law`) from its default parameters (the design model is the nominal plant),
  fed with the plant time the node sees, the sample's stamp ``round(k * 1e9 / rate_hz)``
  ns in seconds (:class:`StampTime`);
- the disturbance: the disturbance node's schedule from the same parameters
  (:func:`schedule_from_params`), sampled at each tick start and held.

:func:`trajectory_run` turns the trajectory into the :class:`~tsla_tools.analysis.
bag_metrics.Run` that :func:`~tsla_tools.analysis.bag_metrics.load_run` reads from the
bag of the same run on the graph (stamps, true state, effort of each sample = the force
applied over the tick before it, the disturbance by stamp), so that
:func:`~tsla_tools.analysis.bag_metrics.run_metrics` measures both the same way. On the
paper's ideal runs the two agree bit for bit (``tests/tsla_tools/experiment``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from tsla_controllers.base import Controller, output_stage
from tsla_msgs_py.types import FloatArray
from tsla_plant.config import PlantConfig
from tsla_plant.disturbance import BandLimitedWhiteNoise, DisturbanceSchedule, Impulse
from tsla_plant.integrate import Trajectory, integrate
from tsla_tools.analysis.bag_metrics import Disturbance, Run
from tsla_tools.experiment.scenario_parts import NodeParams
from tsla_tools.types import PlantValue


def schedule_from_params(params: NodeParams) -> DisturbanceSchedule:
    """The disturbance node's schedule for these parameters (its defaults filled in).

    Impulses at ``impulse.times``; noise from ``noise.start`` (>= 0: a fixed grid, as the
    experiment sets it) until ``noise.stop`` (<= 0 or inf: never).
    """
    from tsla_tools.nodes.specs import DISTURBANCE_SPEC

    v = DISTURBANCE_SPEC.validate(params)
    impulses = [Impulse(v["impulse.magnitude"], v["impulse.width"], v["impulse.target"], t)
                for t in v["impulse.times"]]
    noise = None
    if v["noise.enabled"]:
        if v["noise.start"] < 0:
            raise ValueError("noise.start < 0 (anchored at the first sample the node sees) "
                             "has no offline equivalent; give the start time")
        stop = float(v["noise.stop"])
        noise = BandLimitedWhiteNoise(v["noise.power"], v["noise.ts"], v["noise.seed"],
                                      v["noise.target"], start=v["noise.start"],
                                      stop=None if stop <= 0 or math.isinf(stop) else stop)
    return DisturbanceSchedule(impulses, noise)


def node_law(controller: str, model: Path | None = None) -> Controller:
    """The control law the controller node builds from its default parameters.

    Any registered controller (:mod:`tsla_controllers.registry`):
    ``record.factory(record.spec().validate(values))``, with ``values`` empty but for the
    ``model`` file of a record that ``needs_model``.

    Raises
    ------
    UnknownControllerError
        ``controller`` is not registered (naming the known ones).
    ValueError
        A ``needs_model`` controller without ``model``.
    """
    from tsla_controllers import registry

    record = registry.get(controller)
    values: dict[str, object] = {}
    if record.needs_model:
        if model is None:
            raise ValueError(f"the {controller} controller needs its model file (its "
                             "'model' parameter): pass the trained model")
        values["model"] = str(model)
    return record.factory(record.spec().validate(values))


class StampTime:
    """Hands a law the plant time a controller node sees: the stamp in seconds.

    The node computes with ``stamp_ns * 1e-9``; the offline core's tick time is
    ``k / rate_hz``. The two can differ in the last bit, which a law that integrates over
    time (PI, PID) would notice; this wrapper gives it the node's value.
    """

    def __init__(self, law: Controller, cfg: PlantConfig) -> None:
        self.law = law
        self.cfg = cfg

    def compute(self, t: float, state: FloatArray) -> float:
        k = round(t * self.cfg.rate_hz)
        u = float(self.law.compute(self.cfg.stamp_ns(k) * 1e-9, state))
        if not math.isfinite(u):
            self.law.reset()  # as the node does
        return output_stage(u)  # 0 N for a force no node would accept, as the node answers


def plant_config(plant: Mapping[str, PlantValue]) -> PlantConfig:
    """The plant of a run from its flat parameters (as the plant node reads them)."""
    return PlantConfig.from_flat(dict(plant))


def simulate_run(plant: Mapping[str, PlantValue], controller: str, duration: float,
                 disturbance: NodeParams, anfis_model: Path | None = None) -> Trajectory:
    """One test run on the offline core (module docstring); ``duration`` [s]."""
    cfg = plant_config(plant)
    law = StampTime(node_law(controller, anfis_model), cfg)
    return integrate(duration, cfg.model, cfg.initial_state, law,
                     schedule_from_params(disturbance).value, cfg.actuator, cfg.rate_hz,
                     cfg.substeps, delay_ticks=cfg.command_delay, sensors=cfg.sensors,
                     track_limit=cfg.track_limit)


def trajectory_run(traj: Trajectory, cfg: PlantConfig, path: str = "offline") -> Run:
    """The :class:`Run` the graph's bag of this run reads as (module docstring).

    The state is the true state; with non-exact sensors the measurement is kept as
    ``measured`` and ``state_source`` is ``true_state``, as in a bag from such a plant.
    """
    n = len(traj.t)
    t = np.array([cfg.stamp_ns(k) for k in range(n)], dtype=float) / 1e9
    effort = np.concatenate([[0.0], traj.applied])  # sample 0: nothing applied yet
    u_applied = np.append(effort[1:], effort[-1]) if n > 1 else effort.copy()
    d = traj.disturbances
    dist = Disturbance(t[:-1].copy(), d[:, 0].copy(), d[:, 1].copy())
    truth = traj.measured is not None
    return Run(path=Path(path), t=t, states=traj.states, dev=traj.deviation, effort=effort,
               u_applied=u_applied, disturbance=dist,
               tripped=traj.tripped_at is not None, tripped_at=traj.tripped_at,
               state_source="true_state" if truth else "joint_states",
               measured=traj.measured)
