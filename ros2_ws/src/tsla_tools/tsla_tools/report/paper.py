"""The paper's printed values, its relative claims and the errata the report cites.

Keyed like the measured metrics, so a table can put ours beside the paper's. Source:
``shared/paper/ts-la-paper.md``; errata: ``shared/design/errata.md``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from tsla_msgs_py.formats import JsonObject

INF = math.inf


@dataclass(frozen=True)
class Table2:
    """Table 2: the ANFIS of the paper."""

    inputs: int = 4
    outputs: int = 1
    mfs_per_input: int = 2
    n_train: int = 500
    n_check: int = 91
    epochs: int = 50
    error_tolerance_percent: float = 0.0
    error_percent: float = 0.0443
    rules: int = 16


@dataclass(frozen=True)
class PaperValues:
    """Every value of the paper the report compares with (PI / PID / TS-LA)."""

    source: str
    table2_anfis: Table2
    table3_pi: dict[str, float]
    table4_pid: dict[str, float]
    table4_impulse: dict[str, dict[str, float]]
    table5_noise: dict[str, dict[str, float]]
    notes: tuple[str, ...]

    def table(self, family: str) -> dict[str, dict[str, float]]:
        """The paper's comparison table of a test family (``impulse`` or ``noise``)."""
        return self.table4_impulse if family == "impulse" else self.table5_noise

    def to_dict(self) -> JsonObject:
        return {"source": self.source, "table2_anfis": dict(asdict(self.table2_anfis)),
                "table3_pi": dict(self.table3_pi), "table4_pid": dict(self.table4_pid),
                "table4_impulse": {c: dict(v) for c, v in self.table4_impulse.items()},
                "table5_noise": {c: dict(v) for c, v in self.table5_noise.items()},
                "notes": list(self.notes)}


PAPER = PaperValues(
    source="shared/paper/ts-la-paper.md",
    table2_anfis=Table2(),
    table3_pi={"kp": 27.234, "ki": 85.597},
    table4_pid={"kp": 36.887, "ki": 165.496, "kd": 1.505, "n": 678.646},
    table4_impulse={
        "pi": {"settling_time_s": 17.25, "peak_phi_deg": 2.0, "rise_time_s": 0.10719,
               "ss_error_phi_deg": 0.0, "ss_error_x_m": INF},
        "pid": {"settling_time_s": 12.5, "peak_phi_deg": 1.2, "rise_time_s": 0.06873,
                "ss_error_phi_deg": 0.0, "ss_error_x_m": INF},
        "anfis": {"settling_time_s": 9.75, "peak_phi_deg": 0.3, "rise_time_s": 0.03684,
                  "ss_error_phi_deg": 0.0, "ss_error_x_m": 0.0},
    },
    table5_noise={
        "pi": {"peak_phi_deg": 50.0, "peak_xdot_mps": 8.0},
        "pid": {"peak_phi_deg": 20.0, "peak_xdot_mps": 1.8},
        "anfis": {"peak_phi_deg": 11.0, "peak_xdot_mps": 0.38},
    },
    notes=("Table 4 (impulse comparison) reports means over the impulse magnitudes "
           "10, 20 and 30; rise times are printed in ms (stored here in s)",
           "Table 5 gives the maximum of xdot in 'units' (read here as m/s)",
           "the paper has no LQR column: LQR is the first stage TS-LA learns from"),
)
"""The paper's printed values."""


@dataclass(frozen=True)
class Claim:
    """A relative claim of the paper: "TS-LA is ``percent`` % less/faster/... than ``versus``".

    ``formula`` is ``less`` (``p = 100 (C - TS-LA) / C``) or ``more``
    (``p = 100 (C - TS-LA) / TS-LA``), see :data:`DERIVED_DEFINITIONS`.
    """

    id: str
    family: str
    metric: str
    versus: str
    percent: float
    text: str
    formula: str


CLAIMS: tuple[Claim, ...] = (
    Claim("deflection_pid", "impulse", "peak_phi_deg", "pid", 25.0,
          "PID deflects the pendulum about 25 % more than TS-LA", "more"),
    Claim("settling_pid", "impulse", "settling_time_s", "pid", 22.0,
          "TS-LA settles 22 % faster than PID", "less"),
    Claim("rise_pid", "impulse", "rise_time_s", "pid", 53.6,
          "TS-LA responds 53.6 % faster than PID (rise time)", "less"),
    Claim("noise_phi_pi", "noise", "peak_phi_deg", "pi", 78.0,
          "TS-LA's max deviation of theta is 78 % less than PI's", "less"),
    Claim("noise_phi_pid", "noise", "peak_phi_deg", "pid", 45.0,
          "TS-LA's max deviation of theta is 45 % less than PID's", "less"),
    Claim("noise_xdot_pi", "noise", "peak_xdot_mps", "pi", 95.25,
          "TS-LA's max cart speed is 95.25 % less than PI's", "less"),
    Claim("noise_xdot_pid", "noise", "peak_xdot_mps", "pid", 78.9,
          "TS-LA's max cart speed is 78.9 % less than PID's", "less"),
)

DERIVED_DEFINITIONS: dict[str, str] = {
    "summary mean": ("summary.<family>.<controller>.<metric> = arithmetic mean over the "
                     "runs of that family (e.g. the impulse magnitudes, as Table 4 reports "
                     "means); inf if any run is inf; verdict = the worst verdict"),
    "rel_diff_percent": "TS-LA vs LQR: 100 (TS-LA - LQR) / LQR [%], on the summary means",
    "less": ("claim 'TS-LA is p % less/faster than C': p = 100 (C - TS-LA) / C [%]; 100 if "
             "C is inf and TS-LA finite; null if undefined"),
    "more": "claim 'C deflects p % more than TS-LA': p = 100 (C - TS-LA) / TS-LA [%]",
    "paper_table_percent": "the claim's p recomputed from the paper's own printed table",
    "holds": "true if our p has the claim's sign (TS-LA better), i.e. p > 0",
}
"""Definitions of the numbers the report derives from the runs."""

ERRATA_NOTES: tuple[str, ...] = (
    "Table 1 prints J = 0.06 kg m^2; the numeric A, B, the controllability matrix and the "
    "open-loop poles need I = 0.006 kg m^2 (0.06 gives A43 = 8.07, not 31.18)",
    "eq. 74: A22 = -0.1818, not -1.818",
    "eq. 46-51: the denominator is p = (M+m)(I+m l^2) - (m l)^2 = 0.0132; a4 and a6 are "
    "positive (31.18, 4.545)",
    "eq. 64: K = R^-1 B^T S with u = -K x (the printed minus sign is wrong)",
    "section 4.1.1: Q = diag(1200, 0, 100, 0) weights x 12 times more than theta (the text "
    "says the opposite)",
    "two tables are numbered 4: Table 4 (PID gains) and Table 4 (impulse comparison)",
)
"""The errata that matter for the results, printed in the report."""
