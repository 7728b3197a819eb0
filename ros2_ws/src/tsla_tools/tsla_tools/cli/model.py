"""``tsla model``: the paper's Section 2 for the configured parameters."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, TypedDict

from tsla_msgs_py.formats import JsonObject, ParamValues

if TYPE_CHECKING:
    from tsla_plant.params import PendulumParams

# What the paper prints, and what the errata say about it.
PAPER_PRINTED: JsonObject = {
    "A": [[0, 1, 0, 0], [0, -1.818, 2.673, 0], [0, 0, 0, 1], [0, -0.4545, 31.18, 0]],
    "B": [0, 1.818, 0, 4.545],
    "poles": [0.0, -0.1428, -5.6041, 5.5651],
    "ctrb": [[0, 1.8182, -0.3306, 12.2089], [1.8182, -0.3306, 12.2089, -4.4287],
             [0, 4.5455, -0.8264, 141.8858], [4.5455, -0.8264, 141.8858, -31.3196]],
    "tf_x": {"num": [4.182e-06, 0, -1.25e-04],
             "den": [2.3e-06, 4.182e-07, -7.172e-05, -1.025e-05, 0]},
    "tf_theta": {"num": [1.045e-05, 0], "den": [2.3e-06, 4.182e-07, -7.172e-05, -1.025e-05]},
    "J": 0.06,
}
ERRATA_NOTES = [
    "Table 1 prints J = 0.06 kg m^2; A, B, eq. 53 and the poles are only reproduced with "
    "I = 0.006 kg m^2 (0.06 gives A43 = 8.07).",
    "eq. 74 prints A22 = -1.818; the consistent value is -(I+ml^2)b/p = -0.1818.",
    "eq. 72 prints the numerator constant -1.25e-04; the consistent value (m g l scaled like "
    "the other coefficients) is -1.025e-04.",
    "eq. 46-51: the denominator is p = (M+m)(I+ml^2) - (ml)^2, and a4 = +mgl(M+m)/p, "
    "a6 = +ml/p (the printed signs and 'm_c l + J' are misprints).",
    "eq. 64 prints K = -R^-1 B^T S; the LQR gain is K = R^-1 B^T S with u = -Kx.",
]


def load_params_file(path: str | None, node: str = "plant") -> ParamValues:
    """Flat parameters for ``node`` from a ROS 2 YAML file (``/**:`` and ``node:`` sections),
    checked against every node's parameter spec first
    (:func:`tsla_tools.cli.params_file.check_params_file`).

    Raises
    ------
    UsageError
        If the file is missing, not a ROS 2 parameter file, or names an unknown parameter
        or an invalid value.
    """
    from tsla_tools.cli.params_file import check_params_file, params_for

    if path is None:
        return {}
    return params_for(check_params_file(path), node)


class TransferFunctionReport(TypedDict):
    """A transfer function's coefficients, highest power first (as printed and normalised:
    leading denominator coefficient 1)."""

    num: list[float]
    den: list[float]
    normalised_num: list[float]
    normalised_den: list[float]


class ModelReport(TypedDict):
    """What :func:`model_report` gives: ``tsla model --json`` prints it as one object."""

    params: dict[str, float]
    A: list[list[float]]
    B: list[float]
    C: list[list[float]]
    D: list[float]
    A_numeric_max_abs_diff: float
    tf_x: TransferFunctionReport
    tf_theta: TransferFunctionReport
    poles: list[float]
    poles_imag: list[float]
    ctrb: list[list[float]]
    ctrb_rank: int
    ctrb_det: float
    Q: list[float]
    R: float
    K: list[float]
    paper_printed: JsonObject
    errata: list[str]


def model_report(params: PendulumParams, Q: list[float], R: float) -> ModelReport:
    """Section 2 of the paper for these parameters, as plain data."""
    import numpy as np

    from tsla_controllers.lqr import lqr_gain
    from tsla_plant.linear import linear_model, linearise_numeric, transfer_functions

    lm = linear_model(params)
    num = linearise_numeric(params)
    tfs = transfer_functions(params)
    ctrb = lm.controllability()
    poles = lm.poles()
    K = lqr_gain(params, Q, R)
    return {
        "params": params.to_dict(),
        "A": lm.A.tolist(), "B": lm.B.ravel().tolist(), "C": lm.C.tolist(),
        "D": lm.D.ravel().tolist(),
        "A_numeric_max_abs_diff": float(np.max(np.abs(num.A - lm.A))),
        "tf_x": {"num": tfs["x"].num.tolist(), "den": tfs["x"].den.tolist(),
                 "normalised_num": tfs["x"].normalised().num.tolist(),
                 "normalised_den": tfs["x"].normalised().den.tolist()},
        "tf_theta": {"num": tfs["theta"].num.tolist(), "den": tfs["theta"].den.tolist(),
                     "normalised_num": tfs["theta"].normalised().num.tolist(),
                     "normalised_den": tfs["theta"].normalised().den.tolist()},
        "poles": [float(z.real) for z in poles],
        "poles_imag": [float(z.imag) for z in poles],
        "ctrb": ctrb.tolist(), "ctrb_rank": int(np.linalg.matrix_rank(ctrb)),
        "ctrb_det": float(np.linalg.det(ctrb)),
        "Q": Q, "R": R, "K": K.tolist(),
        "paper_printed": PAPER_PRINTED, "errata": ERRATA_NOTES,
    }


def _fmt_matrix(rows: list[list[float]], width: int = 11) -> str:
    return "\n".join("  [" + " ".join(f"{v:{width}.5g}" for v in row) + " ]" for row in rows)


def _poly(coeffs: list[float]) -> str:
    n = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        if c == 0:
            continue
        power = n - i
        s = "" if power == 0 else ("s" if power == 1 else f"s^{power}")
        terms.append(f"{c:+.5g}{(' ' + s) if s else ''}")
    return " ".join(terms) if terms else "0"


def print_report(rep: ModelReport) -> None:
    p = rep["params"]
    print("TS-LA plant model (paper Section 2, errata-consistent; see shared/design/errata.md)")
    print("parameters: " + ", ".join(f"{k}={v:g}" for k, v in p.items()))
    print("\nA (state [x, xdot, phi, phidot], phi = theta - pi):")
    print(_fmt_matrix(rep["A"]))
    print(f"  (numeric linearisation differs by at most {rep['A_numeric_max_abs_diff']:.1e})")
    print("B^T: [" + " ".join(f"{v:.5g}" for v in rep["B"]) + "]")
    tx, tt = rep["tf_x"], rep["tf_theta"]
    print("\nX(s)/U(s)     = (" + _poly(tx["normalised_num"]) + ") / (" +
          _poly(tx["normalised_den"]) + ")")
    print("Theta(s)/U(s) = (" + _poly(tt["normalised_num"]) + ") / (" +
          _poly(tt["normalised_den"]) + ")")
    print("  (normalised: leading denominator coefficient 1; the paper's eq. 72-73 are scaled)")
    print("\nopen-loop poles: " + ", ".join(f"{v:.4f}" for v in rep["poles"]) +
          "   (a pole in the right half-plane: unstable)")
    print("\ncontrollability matrix [B AB A^2B A^3B]:")
    print(_fmt_matrix(rep["ctrb"]))
    print(f"  rank {rep['ctrb_rank']} (controllable), det {rep['ctrb_det']:.4g}")
    q = rep["Q"]
    shown = f"diag({', '.join(f'{v:g}' for v in q)})" if len(q) == 4 else \
        "[" + "; ".join(" ".join(f"{v:g}" for v in q[i:i + 4]) for i in range(0, 16, 4)) + "]"
    print(f"\nLQR, Q = {shown}, R = {rep['R']:g}:  K = [" +
          ", ".join(f"{v:.3f}" for v in rep["K"]) + "]   (u = -K x)")
    print("\nWhere the paper's printed values differ (errata):")
    for note in rep["errata"]:
        print("  * " + note)


def run(args: argparse.Namespace) -> int:
    from tsla_controllers.lqr import PAPER_Q, PAPER_R
    from tsla_plant.config import PlantConfig

    flat = load_params_file(args.params, "plant")
    model = {k: v for k, v in flat.items() if k.startswith("model.")}
    params = PlantConfig.from_flat(model).model
    lqr_flat = load_params_file(args.params, "lqr")
    Q = [float(v) for v in lqr_flat.get("Q", PAPER_Q)]
    R = float(lqr_flat.get("R", PAPER_R))
    try:
        rep = model_report(params, Q, R)
    except ValueError as exc:  # no LQR gain for these weights on this model
        if args.params is None:
            raise
        from tsla_tools.errors import UsageError

        section = "lqr" if getattr(exc, "name", "") in ("Q", "R") else "plant"
        raise UsageError(f"parameter file {args.params}: {section}: {exc}") from None
    if args.json:
        print(json.dumps(rep))
    else:
        print_report(rep)
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("model", help="print the linear model, poles, controllability and K",
                       description="The paper's Section 2 for the configured parameters.")
    p.add_argument("--params", help="ROS 2 parameter YAML (model.* of the plant, Q/R of lqr)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)
