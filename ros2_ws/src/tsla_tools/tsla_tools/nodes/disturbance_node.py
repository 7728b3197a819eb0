"""``ros2 run tsla_tools disturbance``: the disturbance node (impulses and seeded noise)."""

from __future__ import annotations

import math
import sys
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Unpack

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.clock import Clock, ClockType
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from tsla_msgs_py.cdr import WrenchEncoder
from tsla_msgs_py.diagnostics import diagnostic_array
from tsla_msgs_py.errors import ParamError
from tsla_msgs_py.formats import ParamValues
from tsla_msgs_py.inputs import Reason, RejectLog, SampleClock, read_joint_state
from tsla_msgs_py.node import NodeOptions, SpecNode
from tsla_msgs_py.paramspec import documented
from tsla_msgs_py.plant_time import PlantTime
from tsla_msgs_py.qos import DIAGNOSTICS_QOS, DISTURBANCE_QOS, LOOP_QOS, SERVICE_QOS
from tsla_msgs_py.runtime import run_node
from tsla_msgs_py.topics import DIAGNOSTICS, DISTURBANCE, JOINT_STATES
from tsla_plant.disturbance import (
    NS_PER_S,
    BandLimitedWhiteNoise,
    DisturbanceSchedule,
    Impulse,
    Target,
)
from tsla_plant.errors import DisturbanceError
from tsla_tools.nodes.specs import DISTURBANCE_SPEC


@dataclass(frozen=True)
class DisturbanceConfig:
    """Validated node parameters."""

    magnitude: float
    width: float
    impulse_target: Target
    impulse_times: tuple[float, ...]
    noise_enabled: bool
    power: float
    ts: float
    seed: int
    noise_target: Target
    start: float
    stop: float

    def impulse_at(self, time: float) -> Impulse:
        return Impulse(self.magnitude, self.width, self.impulse_target, time)

    def noise(self, start: float) -> BandLimitedWhiteNoise:
        return BandLimitedWhiteNoise(self.power, self.ts, self.seed, self.noise_target,
                                     start=start, stop=self.stop)


def config_from_values(values: Mapping[str, object]) -> DisturbanceConfig:
    """Validated parameter values (:data:`DISTURBANCE_SPEC`) -> :class:`DisturbanceConfig`,
    with the numerics' own checks across fields (``noise.stop`` after ``noise.start`` ...).

    Raises
    ------
    ParamError
        Naming the parameter and its value.
    """
    v = DISTURBANCE_SPEC.validate(values)
    stop = v["noise.stop"]
    cfg = DisturbanceConfig(
        magnitude=v["impulse.magnitude"], width=v["impulse.width"],
        impulse_target=Target(v["impulse.target"]), impulse_times=v["impulse.times"],
        noise_enabled=v["noise.enabled"], power=v["noise.power"], ts=v["noise.ts"],
        seed=v["noise.seed"], noise_target=Target(v["noise.target"]), start=v["noise.start"],
        stop=math.inf if stop <= 0.0 or math.isinf(stop) else stop)
    try:  # the numerics' own checks (width > 0, power >= 0, ts > 0, stop > start ...)
        cfg.impulse_at(0.0)
        if cfg.start >= 0:
            cfg.noise(cfg.start)  # also checks stop > start
        else:
            BandLimitedWhiteNoise(cfg.power, cfg.ts, cfg.seed, cfg.noise_target)
    except DisturbanceError as exc:
        raise ParamError(_param_name(str(exc))) from None
    return cfg


def _param_name(msg: str) -> str:
    """Rewrite the numerics' field names ('noise power=') as parameter names."""
    for field_, param in (("impulse width=", "impulse.width="),
                          ("impulse amplitude=", "impulse.magnitude="),
                          ("noise power=", "noise.power="), ("noise ts=", "noise.ts="),
                          ("noise seed=", "noise.seed="), ("noise stop=", "noise.stop="),
                          ("noise start=", "noise.start=")):
        msg = msg.replace(field_, param)
    return msg


@documented(DISTURBANCE_SPEC)
class DisturbanceNode(SpecNode[DisturbanceConfig]):
    """Disturbance source of the TS-LA graph: impulses and band-limited white noise.

    Subscribes
        ``joint_states`` (``sensor_msgs/JointState``, ``tsla_msgs_py.qos.LOOP_QOS``):
        only ``header.stamp`` is used: the schedule's times (``impulse.times``,
        ``noise.start``/``stop``) are plant time, the stamp in lockstep and the time since
        the first sample in realtime (epoch stamps: :mod:`tsla_msgs_py.plant_time`). Malformed
        samples and stamps off the plant's clock (the far future, the past) are refused,
        counted on ``diagnostics`` (``rejected_*``) and logged once a second.
        No ``/clock``: with ``use_sim_time`` the node's clock reads the stamp of the last
        accepted sample (:mod:`tsla_msgs_py.sim_time`).
    Publishes
        ``disturbance`` (``geometry_msgs/WrenchStamped``,
        ``tsla_msgs_py.qos.DISTURBANCE_QOS``): exactly one message per received sample,
        stamped with that sample's ``header.stamp``; ``wrench.force.x`` = force on the cart
        [N], ``wrench.torque.z`` = torque about the pole hinge [N m], positive towards
        increasing theta; ``header.frame_id = "disturbance"``. The value is the schedule at
        the sample time (impulses as two cascaded steps, plus noise). In lockstep mode the
        plant waits for the message stamped with the current sample, so a given seed always
        yields the same sequence; in realtime mode the plant applies them as they arrive
        (zero-order hold).
    Services
        ``~/impulse`` (``std_srvs/Trigger``): fire one impulse with the current
        ``impulse.*`` parameters, starting at the next received sample.

    Any parameter change rebuilds the schedule at the next sample; impulses already fired
    through ``~/impulse`` are kept. ``impulse.times`` is a double array: ``[1, 2.5]`` is
    not valid YAML for it (rcl refuses mixed lists), write ``[1.0, 2.5]``.
    """

    SAMPLE_CLOCK = True  # every time is a sample's stamp; timers on the steady clock

    def __init__(self, node_name: str | None = None, **kwargs: Unpack[NodeOptions]) -> None:
        super().__init__(DISTURBANCE_SPEC, node_name, **kwargs)
        self._lock = threading.Lock()
        self._config: DisturbanceConfig = self.prepared
        self._dirty = True
        self._fire_pending = 0
        self._fired: list[Impulse] = []
        self._noise_anchor_ns: int | None = None
        self._schedule = DisturbanceSchedule()
        self.samples = 0
        self._plant_clock = SampleClock()
        self._plant_time = PlantTime()
        self._rejects = RejectLog("joint_states samples")
        self._pub = self.create_publisher(WrenchStamped, DISTURBANCE, DISTURBANCE_QOS)
        self._encode = WrenchEncoder("disturbance")  # CDR bytes out (tsla_msgs_py.cdr)
        self._sub = self.create_subscription(JointState, JOINT_STATES, self._on_sample,
                                             LOOP_QOS, raw=True)  # and in
        self._diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)
        self.create_timer(1.0, self._publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._srv = self.create_service(Trigger, "~/impulse", self._on_impulse,
                                        qos_profile=SERVICE_QOS)
        self.get_logger().info(f"disturbance ready: {self._describe(self._config)}")

    def check(self, values: ParamValues) -> DisturbanceConfig:
        return config_from_values(values)

    def apply(self, values: ParamValues, changed: set[str], prepared: DisturbanceConfig) -> None:
        cfg: DisturbanceConfig = prepared
        with self._lock:
            self._config = cfg
            self._dirty = True
            if any(n.startswith("noise.") for n in changed) and cfg.start < 0:
                self._noise_anchor_ns = None  # re-anchor at the next sample
        self.get_logger().info(f"parameters set: {self._describe(cfg)}")

    @staticmethod
    def _describe(cfg: DisturbanceConfig) -> str:
        noise = (f"noise power={cfg.power} ts={cfg.ts} seed={cfg.seed} on "
                 f"{cfg.noise_target.value} from {cfg.start} to {cfg.stop}"
                 if cfg.noise_enabled else "noise off")
        return (f"impulse {cfg.magnitude} x {cfg.width} s on {cfg.impulse_target.value} at "
                f"{list(cfg.impulse_times)}; {noise}")

    def _on_impulse(self, _request: Trigger.Request,
                    response: Trigger.Response) -> Trigger.Response:
        with self._lock:
            self._fire_pending += 1
            cfg = self._config
        response.success = True
        response.message = (f"impulse {cfg.magnitude} x {cfg.width} s on "
                            f"{cfg.impulse_target.value} at the next sample")
        self.get_logger().info(response.message)
        return response

    def _rebuild(self, stamp_ns: int) -> None:
        cfg = self._config
        impulses = [cfg.impulse_at(t) for t in cfg.impulse_times] + self._fired
        noise = None
        if cfg.noise_enabled:
            if cfg.start < 0:
                if self._noise_anchor_ns is None:
                    self._noise_anchor_ns = stamp_ns
                start = self._noise_anchor_ns / NS_PER_S
            else:
                start = cfg.start
            if cfg.stop > start:  # a stop already passed at the anchor: no noise
                noise = cfg.noise(start)
        self._schedule = DisturbanceSchedule(impulses, noise)
        self._dirty = False

    def value_at(self, stamp_ns: int) -> tuple[float, float]:
        """Schedule value at a sample's plant time [ns since the first sample: the stamp
        in lockstep, :mod:`tsla_msgs_py.plant_time`], after applying pending changes."""
        with self._lock:
            if self._fire_pending:
                cfg = self._config
                for _ in range(self._fire_pending):
                    self._fired.append(cfg.impulse_at(stamp_ns / NS_PER_S))
                self._fire_pending = 0
                self._dirty = True
            if self._dirty:
                self._rebuild(stamp_ns)
            return self._schedule.value_ns(stamp_ns)

    def _on_sample(self, msg: bytes) -> None:
        got = read_joint_state(msg)
        if isinstance(got, Reason):
            self._rejects.reject(got)
            return
        stamp_ns = got[0]
        reason = self._plant_clock.judge(stamp_ns)
        if reason is not None:
            self._rejects.reject(reason)
            return
        force, torque = self.value_at(self._plant_time.since(stamp_ns))
        sec, nsec = divmod(stamp_ns, NS_PER_S)
        self._pub.publish(self._encode(sec, nsec, force, tz=torque))
        self.samples += 1
        self.advance_clock(stamp_ns)  # after the answer: off the loop's path

    def _publish_diagnostics(self) -> None:
        line = self._rejects.line()
        if line:
            self.get_logger().warning(line)
        status = DiagnosticStatus(name="tsla/disturbance", level=DiagnosticStatus.OK,
                                  message=self._describe(self._config))
        values = {"samples": self.samples, **self._rejects.diagnostics()}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self._diag.publish(diagnostic_array(self, status))


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run tsla_tools disturbance``."""
    return run_node(DisturbanceNode, args)


if __name__ == "__main__":
    sys.exit(main())
