r"""The sampled plant for N cases at once: arrays with the batch on the last axis (no ROS).

:func:`simulate` runs N cart-poles (each with its own physical parameters, actuator,
command delay, initial state and disturbance) under one batched control law, tick by tick,
with exactly the arithmetic of the per-case core (:class:`tsla_plant.simulator.PlantSim`
driven by :func:`tsla_plant.integrate.integrate`): the same RK4 sub-steps, zero-order
hold, actuator (``ideal``, or ``dc_motor`` with back-EMF and ``±v_max`` saturation), track
trip, end stops, divergence freeze and delay pipeline, operation for operation: every
trajectory equals the per-case one to rounding (bit for bit; tests check 1e-12). The loop
at tick k (``t_k = k / rate_hz``), for every case at once:

1. ``y_k = sensor(s_k)``: the measurement stage (:class:`~tsla_plant.batch_sensors.BatchSensors`,
   the hardware profile's encoders, velocity filter, noise and measurement delay; the true
   state by default), as the deviation ``[x, xdot, phi, phidot]``;
2. ``u_k = law.compute(t_k, dev)``, a non-finite command is replaced by 0 N and its time
   noted (``first_bad``), as ``robustness._FiniteGuard`` does; one beyond the graph's
   bound (``LIMITS.force``) is 0 N too, as the controller nodes answer;
3. the delay pipeline gives ``u_{k-d}`` (0 N before the first one arrives);
4. ``s_{k+1} = RK4^substeps(s_k; u_{k-d}, d(t_k))`` with the inputs held (the DAC
   quantises a ``dc_motor`` voltage; carts with dry friction take the stick-slip sub-step
   of :mod:`tsla_plant.batch_friction`; a cart past an end stop is put on it after each
   sub-step, :func:`tsla_plant.dynamics.end_stop`).

Shapes: parameters ``(N,)``; the state, four ``(N,)`` arrays; :class:`BatchTrajectory`
``states (4, n + 1, N)`` (component, sample, case). Equations of :mod:`tsla_plant.dynamics`:

.. math::

    (M + m)\ddot x + b\dot x + m l\ddot\theta\cos\theta - m l\dot\theta^2\sin\theta = F

    (I + m l^2)\ddot\theta + m g l\sin\theta = -m l\ddot x\cos\theta + \tau
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tsla_msgs_py.inputs import LIMITS
from tsla_msgs_py.types import BoolArray, FloatArray, IntArray
from tsla_plant.actuator import ActuatorKind, ActuatorParams
from tsla_plant.batch_friction import DryFriction
from tsla_plant.batch_inputs import BatchDisturbance, BatchLaw, MeasurementStage
from tsla_plant.batch_trajectory import BatchTrajectory, wrap_angle
from tsla_plant.dynamics import end_stops
from tsla_plant.errors import ParameterError
from tsla_plant.params import PendulumParams
from tsla_plant.simulator import DIVERGENCE_LIMIT

__all__ = ["BatchDisturbance", "BatchLaw", "BatchPlant", "BatchTrajectory", "MeasurementStage",
           "simulate", "wrap_angle"]


@dataclass(frozen=True)
class BatchPlant:
    """N plants as arrays (SI units, shapes ``(N,)``).

    Attributes
    ----------
    cart_mass, pole_mass, cart_friction, pole_length, pole_inertia, gravity : ndarray
        M [kg], m [kg], b [N s/m], l [m], I [kg m^2], g [m/s^2] of each case.
    dc_motor : ndarray of bool
        The case's actuator is ``dc_motor`` (else ``ideal``).
    force_per_volt, damping : ndarray
        ``ActuatorParams.force_per_volt`` [N/V] and ``.damping`` [N s/m] (1 and 0 for
        ``ideal`` cases, unused there).
    emf_gain : ndarray
        ``Kg * Km`` of the back-EMF compensation [V s/rad], 0 where compensation is off.
    pinion_radius, v_max : ndarray
        r_mp [m] and the amplifier limit [V] (inf for ``ideal``).
    dac_step : ndarray
        DAC step ``2 v_max / 2**dac_bits`` [V] (0: exact), ``dc_motor`` only.
    coulomb_friction, static_friction : ndarray
        F_c and F_s of the cart's dry friction [N] (0: none).
    """

    cart_mass: FloatArray
    pole_mass: FloatArray
    cart_friction: FloatArray
    pole_length: FloatArray
    pole_inertia: FloatArray
    gravity: FloatArray
    dc_motor: BoolArray
    force_per_volt: FloatArray
    damping: FloatArray
    emf_gain: FloatArray
    pinion_radius: FloatArray
    v_max: FloatArray
    dac_step: FloatArray
    coulomb_friction: FloatArray
    static_friction: FloatArray

    @property
    def n(self) -> int:
        """Number of cases N."""
        return int(self.cart_mass.shape[0])

    @classmethod
    def from_params(cls, pendulums: Sequence[PendulumParams],
                    actuators: Sequence[ActuatorParams] | ActuatorParams | None = None
                    ) -> BatchPlant:
        """Stack per-case parameter records (validated by their own dataclasses).

        ``actuators``: one per case, one for all, or ``None`` (ideal).
        """
        n = len(pendulums)
        if n < 1:
            raise ParameterError("pendulums", [], "at least one PendulumParams")
        if actuators is None or isinstance(actuators, ActuatorParams):
            acts: Sequence[ActuatorParams] = [actuators or ActuatorParams()] * n
        else:
            acts = actuators
        if len(acts) != n:
            raise ParameterError("actuators", f"{len(acts)} records",
                                 f"one per pendulum ({n}) or a single ActuatorParams")

        def col(values: list[float]) -> FloatArray:
            return np.array(values, dtype=float)

        dc = [a.kind is ActuatorKind.DC_MOTOR for a in acts]
        bits = [a.dac_bits if d else 0 for a, d in zip(acts, dc)]
        return cls(
            cart_mass=col([p.cart_mass for p in pendulums]),
            pole_mass=col([p.pole_mass for p in pendulums]),
            cart_friction=col([p.cart_friction for p in pendulums]),
            pole_length=col([p.pole_length for p in pendulums]),
            pole_inertia=col([p.pole_inertia for p in pendulums]),
            gravity=col([p.gravity for p in pendulums]),
            dc_motor=np.array(dc, dtype=bool),
            # the dataclass properties give the per-case core's exact constants
            force_per_volt=col([a.force_per_volt if d else 1.0 for a, d in zip(acts, dc)]),
            damping=col([a.damping if d else 0.0 for a, d in zip(acts, dc)]),
            emf_gain=col([a.gear_ratio * a.back_emf_constant
                          if d and a.back_emf_compensation else 0.0 for a, d in zip(acts, dc)]),
            pinion_radius=col([a.pinion_radius for a in acts]),
            v_max=col([a.v_max if d else math.inf for a, d in zip(acts, dc)]),
            dac_step=col([2.0 * a.v_max / 2**b if b else 0.0 for a, b in zip(acts, bits)]),
            coulomb_friction=col([p.coulomb_friction for p in pendulums]),
            static_friction=col([p.static_friction for p in pendulums]),
        )


def _saturate(v: FloatArray, limit: FloatArray) -> FloatArray:
    """``min(max(v, -limit), limit)`` with Python's ``min``/``max`` semantics."""
    low = np.where(-limit > v, -limit, v)
    out: FloatArray = np.where(limit < low, limit, low)
    return out


def _as_delays(delay_ticks: int | Sequence[int] | IntArray, n: int) -> IntArray:
    d = np.asarray(delay_ticks)
    if d.ndim == 0:
        d = np.full(n, d)
    if d.shape != (n,) or not np.issubdtype(d.dtype, np.integer) or np.any(d < 0):
        raise ParameterError("delay_ticks", d.tolist() if d.size < 8 else f"array {d.shape}",
                             f"an integer >= 0, or {n} of them")
    return d.astype(np.int64)


def _initial(initial_state: FloatArray | Sequence[float] | None, n: int) -> FloatArray:
    if initial_state is None:
        s = np.tile(np.array([0.0, 0.0, math.pi, 0.0]), (n, 1))
    else:
        s = np.asarray(initial_state, dtype=float)
        s = np.tile(s, (n, 1)) if s.shape == (4,) else s
    if s.shape != (n, 4) or not np.all(np.isfinite(s)):
        raise ParameterError("initial_state", f"shape {s.shape}",
                             f"4 finite numbers [x, xdot, theta, thetadot], or ({n}, 4)")
    out: FloatArray = np.ascontiguousarray(s.T)
    return out


class _Rk4:
    """The per-case core's RK4 step (``dynamics.step_rk4``) over arrays.

    The state is stacked, ``Z = [x, xdot, theta, thetadot]`` of shape ``(4, N)``, and so is
    each stage's derivative ``E = [xdot_k, xddot_k, thetadot_k, thetaddot_k]``: then
    ``Z + h E`` is exactly the scalar code's ``v + h a``, ``th + h w``, ``w + h b`` (its
    first row is not used by the stage), and ``Z + k (E1 + 2 E2 + 2 E3 + E4)`` its update,
    element by element in the same order.
    """

    def __init__(self, plant: BatchPlant) -> None:
        m, l = plant.pole_mass, plant.pole_length
        self.b = plant.cart_friction
        self.ml = m * l
        self.a11 = plant.cart_mass + m
        self.a22 = plant.pole_inertia + m * l * l
        self.a11a22 = self.a11 * self.a22
        self.mgl = m * plant.gravity * l

    def deriv(self, Z: FloatArray, f: FloatArray, tau: FloatArray) -> FloatArray:
        """``E = dZ/dt`` for the stage force ``f``, as ``dynamics.accelerations``."""
        v, th, w = Z[1], Z[2], Z[3]
        E = np.empty_like(Z)
        E[0] = v
        E[2] = w
        c = np.cos(th)
        s = np.sin(th)
        a12 = self.ml * c
        r1 = f - self.b * v + self.ml * w * w * s
        r2 = tau - self.mgl * s
        det = self.a11a22 - a12 * a12
        np.divide(self.a22 * r1 - a12 * r2, det, out=E[1])
        np.divide(self.a11 * r2 - a12 * r1, det, out=E[3])
        return E

    def step(self, Z: FloatArray, dt: float, base: FloatArray, damp: FloatArray | None,
             df: FloatArray, tau: FloatArray, fc: FloatArray | None = None
             ) -> tuple[FloatArray, FloatArray]:
        """One step of ``dt`` [s] -> (new Z, RK4-weighted mean stage force).

        The stage force is ``(base - damp * xdot) + df`` (the actuator plus the
        disturbance force), minus the Coulomb force ``fc`` if given; ``damp=None`` means
        a force constant over the step, ``base + df`` (every case ``ideal``, or tripped).
        """
        h = 0.5 * dt

        def force(v: FloatArray) -> FloatArray:
            f = base + df if damp is None else base - damp * v + df
            return f if fc is None else f - fc

        if damp is None:
            f1 = f2 = f3 = f4 = force(Z[1])
        else:
            f1 = force(Z[1])
        E1 = self.deriv(Z, f1, tau)
        Z2 = Z + h * E1
        if damp is not None:
            f2 = force(Z2[1])
        E2 = self.deriv(Z2, f2, tau)
        Z3 = Z + h * E2
        if damp is not None:
            f3 = force(Z3[1])
        E3 = self.deriv(Z3, f3, tau)
        Z4 = Z + dt * E3
        if damp is not None:
            f4 = force(Z4[1])
        E4 = self.deriv(Z4, f4, tau)
        k = dt / 6.0
        return Z + k * (E1 + 2 * E2 + 2 * E3 + E4), (f1 + 2 * f2 + 2 * f3 + f4) / 6.0


def simulate(plant: BatchPlant, law: BatchLaw | None, duration: float, *,
             rate_hz: float = 200.0, substeps: int = 5,
             initial_state: FloatArray | Sequence[float] | None = None,
             disturbance: BatchDisturbance | None = None,
             delay_ticks: int | Sequence[int] | IntArray = 0, track_limit: float = math.inf,
             sensor: MeasurementStage | None = None,
             command_bound: float = LIMITS.force,
             track_end: float = math.inf) -> BatchTrajectory:
    """Run N sampled plants for ``duration`` seconds under one batched law.

    Parameters
    ----------
    plant : BatchPlant
        The N plants.
    law : BatchLaw or None
        ``compute(t, dev (4, N)) -> (N,)`` forces [N] (reset here first); ``None``: 0 N.
    duration : float
        Simulated time [s]; ``round(duration * rate_hz)`` ticks.
    rate_hz, substeps : float, int
        Control rate [Hz] and RK4 steps per tick (shared by the batch).
    initial_state : array (4,) or (N, 4), optional
        ``[x, xdot, theta, thetadot]`` (default upright at rest).
    disturbance : BatchDisturbance, optional
        Per-tick ``[force (N), torque (N m)]``, per case or shared.
    delay_ticks : int or (N,) ints
        Command transport delay per case [ticks].
    track_limit : float
        |x| [m] beyond which a case's amplifier trips off for good (``inf``: none). The
        batch runs on to the end; cut a case at ``tripped_at`` for ``stop_on_trip``.
    sensor : MeasurementStage, optional
        Measurement stage between the plant and the law (default: the true state).
    command_bound : float
        A command beyond +-this [N] is answered with 0 N, as the controller nodes do
        (``inf``: every finite command is applied).
    track_end : float
        The track's end stops [m] (``inf``: none), as ``PlantSim``'s: a case that meets one
        has ``|x| = track_end`` exactly in ``states`` while it is on the stop.
    """
    for name, value, ok, want in (
            ("rate_hz", rate_hz, math.isfinite(rate_hz) and 0 < rate_hz <= 1000, "in (0, 1000] Hz"),
            ("substeps", substeps, int(substeps) == substeps and substeps >= 1, "an integer >= 1"),
            ("track_limit", track_limit, track_limit > 0, "> 0 (inf for no limit)"),
            ("track_end", track_end, track_end > 0, "> 0 [m] (inf for no end stops)")):
        if not ok:
            raise ParameterError(name, value, want)
    N = plant.n
    rate = float(rate_hz)
    n = round(duration * rate)
    delays = _as_delays(delay_ticks, N)
    dist = disturbance if disturbance is not None else BatchDisturbance.zero(n)
    if dist.n_ticks < n:
        raise ParameterError("disturbance", f"{dist.n_ticks} ticks", f">= {n} ticks")
    Z = _initial(initial_state, N)
    rk = _Rk4(plant)
    stops = math.isfinite(track_end)
    gain = rk.ml / rk.a22  # m l / (I + m l^2), the pendulum's share of a cart's stop
    h = (1.0 / rate) / int(substeps)
    t = np.arange(n + 1) / rate
    states = np.empty((4, n + 1, N))
    commands, applied = np.empty((n, N)), np.empty((n, N))
    dists = np.empty((2, n, N))
    states[:, 0] = Z
    tripped, diverged = np.zeros(N, dtype=bool), np.zeros(N, dtype=bool)
    tripped_at, diverged_at, first_bad = (np.full(N, math.nan) for _ in range(3))
    depth = int(delays.max()) + 1
    pipe = np.zeros((depth, N))
    cols = np.arange(N)
    dc = plant.dc_motor
    any_dc = bool(dc.any())
    quantised = bool(np.any(plant.dac_step > 0))
    friction = DryFriction(plant, rk) if bool(np.any(plant.coulomb_friction > 0)
                                              | np.any(plant.static_friction > 0)) else None
    measured = None if sensor is None else np.empty((4, n + 1, N))
    if law is not None:
        law.reset()
    if sensor is not None:
        sensor.reset(Z)
    with np.errstate(all="ignore"):
        for k in range(n):
            tk = float(t[k])
            meas = Z if sensor is None else sensor.measure(k, tk, Z)
            if measured is not None:
                measured[:, k] = meas
            if law is None:
                u = np.zeros(N)
            else:
                dev = np.stack([meas[0], meas[1], wrap_angle(meas[2] - math.pi), meas[3]])
                u = np.asarray(law.compute(tk, dev), dtype=float)
                bad = ~np.isfinite(u)
                if bad.any():
                    first_bad = np.where(bad & np.isnan(first_bad), tk, first_bad)
                    u = np.where(bad, 0.0, u)
                u = np.where(np.abs(u) > command_bound, 0.0, u)  # as the nodes answer
            pipe[k % depth] = u
            u_app = np.where(k >= delays, pipe[(k - delays) % depth, cols], 0.0)
            df, tau = (np.broadcast_to(a, (N,)) for a in dist.at(k))
            v = Z[1]
            if any_dc:
                volt = u_app / plant.force_per_volt + plant.emf_gain * v / plant.pinion_radius
                # min(max(v, -v_max), v_max) with Python's min/max semantics
                volt = _saturate(volt, plant.v_max)
                if quantised:  # the DAC: round to its step, saturate again
                    step = plant.dac_step
                    q = _saturate(step * np.rint(volt / np.where(step > 0, step, 1.0)),
                                  plant.v_max)
                    volt = np.where(step > 0, q, volt)
                volt = np.where(dc, volt, u_app)
            else:
                volt = u_app
            volt = np.where(tripped, 0.0, volt)
            on_dc = dc & ~tripped
            if on_dc.any():
                base = np.where(on_dc, plant.force_per_volt * volt, volt)
                damp: FloatArray | None = np.where(on_dc, plant.damping, 0.0)
            else:
                base, damp = volt, None
            nZ = Z
            total = np.zeros(N)
            for _ in range(int(substeps)):
                if friction is None:
                    nZ, mean = rk.step(nZ, h, base, damp, df, tau)
                else:
                    nZ, mean = friction.step(nZ, h, base, damp, df, tau)
                if stops:
                    nZ = end_stops(nZ, track_end, gain)
                total = total + mean
            ok = (np.isfinite(nZ).all(axis=0) & (np.abs(nZ[1]) < DIVERGENCE_LIMIT)
                  & (np.abs(nZ[3]) < DIVERGENCE_LIMIT))
            frozen = diverged | ~ok
            newly = frozen & ~diverged
            if newly.any():
                diverged_at = np.where(newly, float(t[k + 1]), diverged_at)
            diverged = frozen
            if frozen.any():
                Z = np.where(frozen, Z, nZ)
                total = np.where(frozen, 0.0, total)
            else:
                Z = nZ
            trip_now = ~tripped & (np.abs(Z[0]) > track_limit)
            if trip_now.any():
                tripped_at = np.where(trip_now, float(t[k + 1]), tripped_at)
                tripped = tripped | trip_now
            commands[k] = u_app
            applied[k] = total / int(substeps) - df
            dists[0, k], dists[1, k] = df, tau
            states[:, k + 1] = Z
        if measured is not None and sensor is not None:
            measured[:, n] = sensor.measure(n, float(t[n]), Z)
    return BatchTrajectory(t=t, states=states, commands=commands, applied=applied,
                           disturbances=dists, tripped_at=tripped_at, diverged_at=diverged_at,
                           first_bad=first_bad, measured=measured)
