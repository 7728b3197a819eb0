r"""A sampled certificate of a claimed region of attraction (no ROS).

The claim: a registered controller recovers (:func:`~tsla_tools.analysis.roa.core.recovered`,
the regions study's :class:`~tsla_tools.analysis.roa.core.Criterion`) from every start of the
region

.. math::

    \mathcal R = \{[x, \dot x, \phi, \dot\phi] = [0, 0, \phi_0, \dot\phi_0] :
    |\phi_0| \le \phi_{max},\ |\dot\phi_0| \le \dot\phi_{max}\}

(the cart at rest at the origin). Sampled validation in the manner of Hertneck et al. (2018,
"Learning an approximate model predictive controller with guarantees"): draw ``n`` starts
i.i.d. uniformly from :math:`\mathcal R` (seeded), run each on the offline core (one
:func:`~tsla_tools.analysis.roa.core.trial`, the plant of the regions study) and count the
recovered ones, :math:`\hat p = k / n`. Each outcome is a Bernoulli variable with mean
:math:`p`, the fraction of :math:`\mathcal R` (by area; by length when
``phidot_max = 0``) that the controller recovers, so by
Hoeffding's one-sided inequality, with probability at least :math:`1 - \delta` over the draw,

.. math::

    p \ge \underline p = \hat p - \sqrt{\frac{\ln(1/\delta)}{2 n}}

(clipped at 0). With :math:`\delta = 0.01` and ``n = 1000`` the margin is 0.048: every
one of 1000 starts recovered certifies that at least 95.2 % of the region is recovered, at
99 % confidence. The bound says nothing about *which* starts fail; the figure of the
samples shows where the failures lie.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from tsla_controllers import registry
from tsla_msgs_py.formats import JsonObject, ParamValues
from tsla_msgs_py.types import FloatArray
from tsla_tools.analysis.roa.core import (
    Criterion,
    RoaPlant,
    law_factory,
    recovered,
    trial,
)
from tsla_tools.analysis.strict_json import Fields
from tsla_tools.types import Progress

SCHEMA = "tsla.roa.certificate/1"
"""The certificate record's schema tag."""
DELTA = 0.01
"""Default confidence parameter: the bound holds with probability 1 - delta = 99 %."""


def hoeffding_lower(p_hat: float, n: int, delta: float = DELTA) -> float:
    r"""One-sided Hoeffding lower confidence bound on a Bernoulli mean.

    .. math::

        \underline p = \max\left(0,\ \hat p - \sqrt{\ln(1/\delta) / (2 n)}\right)

    Parameters
    ----------
    p_hat : float
        Observed success fraction, in [0, 1].
    n : int
        Number of i.i.d. samples, >= 1.
    delta : float
        The bound fails with probability at most ``delta``, in (0, 1).

    Raises
    ------
    ValueError
        A value outside its range (the message names it).
    """
    if not 0.0 <= p_hat <= 1.0:
        raise ValueError(f"p_hat={p_hat!r} is invalid: give a fraction in [0, 1]")
    if int(n) != n or n < 1:
        raise ValueError(f"n={n!r} is invalid: give a whole number of samples >= 1")
    if not 0.0 < delta < 1.0:
        raise ValueError(f"delta={delta!r} is invalid: give a probability in (0, 1), e.g. "
                         "0.01 for 99 % confidence")
    return max(0.0, p_hat - math.sqrt(math.log(1.0 / delta) / (2.0 * n)))


@dataclass(frozen=True)
class Region:
    """The claimed region: ``|phi_0| <= phi_max`` [rad], ``|phidot_0| <= phidot_max``
    [rad/s], cart at rest at ``x = 0``."""

    phi_max: float
    phidot_max: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.phi_max) and 0.0 < self.phi_max < math.pi):
            raise ValueError(f"phi_max={self.phi_max!r} rad is invalid: give a half-width in "
                             "(0, pi) rad")
        if not (math.isfinite(self.phidot_max) and self.phidot_max >= 0.0):
            raise ValueError(f"phidot_max={self.phidot_max!r} rad/s is invalid: give a "
                             "finite half-width >= 0 (0: from rest)")

    def sample(self, n: int, seed: int) -> FloatArray:
        """``n`` starts drawn uniformly from the region, shape ``(n, 2)``: columns
        ``phi_0`` [rad] and ``phidot_0`` [rad/s]; the same ``seed`` gives the same draw."""
        if int(n) != n or n < 1:
            raise ValueError(f"n={n!r} is invalid: give a whole number of samples >= 1")
        rng = np.random.default_rng(seed)
        out: FloatArray = np.column_stack([
            rng.uniform(-self.phi_max, self.phi_max, int(n)),
            rng.uniform(-self.phidot_max, self.phidot_max, int(n))])
        return out

    def to_dict(self) -> JsonObject:
        return {"phi_max_rad": self.phi_max, "phidot_max_rad_s": self.phidot_max}

    @classmethod
    def from_dict(cls, data: object, where: str = "region", source: str = "<record>"
                  ) -> Region:
        """The region of ``to_dict`` (:class:`~tsla_tools.errors.RecordError` naming a
        missing, unknown or mistyped key)."""
        f = Fields(data, where, source)
        r = cls(f.float_("phi_max_rad"), f.float_("phidot_max_rad_s"))
        f.done()
        return r


@dataclass(frozen=True)
class Certificate:
    """One controller's sampled certificate of one region (module docstring).

    Attributes
    ----------
    samples : tuple of (phi_0 [rad], phidot_0 [rad/s], recovered)
        Every start, in the order drawn.
    wall_s : float
        Wall time of the trials [s].
    """

    controller: str
    plant: RoaPlant
    criterion: Criterion
    region: Region
    seed: int
    delta: float
    samples: tuple[tuple[float, float, bool], ...]
    options: ParamValues = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def n(self) -> int:
        return len(self.samples)

    @property
    def successes(self) -> int:
        return sum(1 for _, _, ok in self.samples if ok)

    @property
    def fraction(self) -> float:
        """:math:`\\hat p`, the recovered fraction of the samples."""
        return self.successes / self.n

    @property
    def lower_bound(self) -> float:
        """The Hoeffding lower bound on the recovered fraction of the region."""
        return hoeffding_lower(self.fraction, self.n, self.delta)

    def to_dict(self) -> JsonObject:
        return {"schema": SCHEMA, "controller": self.controller,
                "display": registry.display(self.controller), "plant": self.plant.to_dict(),
                "criterion": self.criterion.to_dict(),
                "criterion_text": self.criterion.describe(), "region": self.region.to_dict(),
                "seed": self.seed, "delta": self.delta, "n": self.n,
                "successes": self.successes, "fraction": self.fraction,
                "hoeffding_lower_bound": self.lower_bound, "options": dict(self.options),
                "samples": {"phi0_rad": [s[0] for s in self.samples],
                            "phidot0_rad_s": [s[1] for s in self.samples],
                            "recovered": [s[2] for s in self.samples]},
                "wall_s": self.wall_s}

    @classmethod
    def from_dict(cls, data: object, source: str = "<record>") -> Certificate:
        """The certificate of ``to_dict``.

        Raises
        ------
        tsla_tools.errors.RecordError
            Another schema (is this a ``tsla roa certify`` record?), or a key missing,
            unknown or mistyped (the message names ``source`` and the key's path).
        """
        f = Fields(data, source=source)
        if f.raw("schema", None) != SCHEMA:
            raise f.error("schema", f"{f.data.get('schema')!r} is not {SCHEMA!r}: is this a "
                          "tsla roa certify record?")
        for derived in ("display", "criterion_text", "n", "successes", "fraction",
                        "hoeffding_lower_bound"):
            f.raw(derived)  # derived from the samples and the names
        s = f.obj("samples")
        phis, rates = s.floats("phi0_rad"), s.floats("phidot0_rad_s")
        oks = s.list_("recovered")
        if not (len(phis) == len(rates) == len(oks)) or not all(isinstance(v, bool)
                                                                 for v in oks):
            raise s.error("", f"expected three lists of the same length (phi0_rad, "
                          f"phidot0_rad_s and recovered: true/false), got {len(phis)}, "
                          f"{len(rates)} and {len(oks)} items")
        samples = tuple((p, w, bool(ok)) for p, w, ok in zip(phis, rates, oks))
        s.done()
        cert = cls(f.str_("controller"), RoaPlant.from_dict(f.raw("plant"), source=source),
                   Criterion.from_dict(f.raw("criterion"), source=source),
                   Region.from_dict(f.raw("region"), source=source), f.int_("seed"),
                   f.float_("delta"),
                   samples, dict(f.obj("options").data), f.float_("wall_s"))
        f.done()
        return cert


def certify(name: str, region: Region, n: int, seed: int, *, plant: RoaPlant,
            criterion: Criterion, delta: float = DELTA,
            options: Mapping[str, object] | None = None,
            progress: Progress | None = None) -> Certificate:
    """Run ``n`` trials of controller ``name`` from starts drawn uniformly from ``region``.

    Parameters
    ----------
    name : str
        A registered controller (designed on ``plant`` as in the regions study).
    region : Region
        The claimed region.
    n, seed : int
        Number of samples and the seed of their draw.
    plant, criterion : RoaPlant, Criterion
        The trials' plant and success criterion (those of ``tsla roa``).
    delta : float
        Confidence parameter of the bound, in (0, 1).
    options : mapping, optional
        Values of the controller's parameters.
    progress : callable, optional
        Receives a line about every 2 % of the trials (and the last).

    Raises
    ------
    tsla_tools.errors.StudyError
        An unknown controller or an option it refuses, before any trial runs.
    ValueError
        ``n``, ``delta`` or the region out of range.
    """
    hoeffding_lower(1.0, n, delta)  # refuses a bad n or delta before any trial runs
    opts = dict(options or {})
    factory = law_factory(name, plant, opts)
    starts = region.sample(n, seed)
    every = max(1, n // 50)
    start = time.perf_counter()
    out: list[tuple[float, float, bool]] = []
    for i, (phi, w) in enumerate(starts, 1):
        tr = trial(plant, factory(), float(phi), float(w), criterion.duration)
        out.append((float(phi), float(w), recovered(tr, criterion)))
        if progress is not None and (i % every == 0 or i == n):
            wall = time.perf_counter() - start
            k = sum(1 for *_, ok in out if ok)
            progress(f"{name}: {i}/{n} trials, {k} recovered ({k / i:.3f}); {wall:.0f} s, "
                     f"about {wall / i * (n - i):.0f} s left")
    return Certificate(name, plant, criterion, region, int(seed), float(delta), tuple(out),
                       opts, time.perf_counter() - start)
