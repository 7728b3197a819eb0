"""Time per decision of the study's laws, on the states of one run (``make bench``'s
``decisions`` section; ``python benchmarks/bench_decisions.py``).

The states are an LQR run from 10 deg from rest on the offline core at 1 kHz (the plant of
``tsla roa``). Each law's ``compute`` is timed call by call with ``perf_counter`` over those
states, three times; the figures are the medians of the three runs' median and p99. The
student is the bench's student (``results-dagger-ip02/student.json``) when ``make
dagger-ip02`` has run, else a model of its shape (32 first-order rules over x, xdot,
sin phi, cos phi, phidot; its decision time depends on the shape only). It is timed with
its C evaluation (``anfis/_ceval.c``) and with the Python one, beside the 1 ms tick of a
1 kHz loop and the LQR. The NMPC is timed on the first 100 states (its IPOPT solve).
"""

from __future__ import annotations

import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
STUDENT = ROOT / "results-dagger-ip02" / "student.json"
TICK_US = 1000.0
"""The period of a 1 kHz loop [us]."""


def _student() -> tuple[Any, str]:
    from tsla_controllers.anfis.features import TRIG, features
    from tsla_controllers.anfis.io import read_model
    from tsla_controllers.anfis.model import genfis_grid

    if STUDENT.is_file():
        return read_model(STUDENT).model, str(STUDENT.relative_to(ROOT))
    rng = np.random.default_rng(0)
    model = genfis_grid(features("trig", rng.uniform(-1, 1, (200, 4))), 2,
                        input_names=list(TRIG))
    model.consequents[:] = rng.normal(size=model.consequents.shape)
    return model, "a model of the student's shape (32 rules, 5 inputs; make dagger-ip02 not run)"


def _times(fn: Callable[[float, Any], float], states: np.ndarray) -> tuple[float, float]:
    """Median and p99 of one pass [us]."""
    dt = []
    for x in states:
        t = time.perf_counter()
        fn(0.0, x)
        dt.append(time.perf_counter() - t)
    a = 1e6 * np.array(dt)
    return float(np.median(a)), float(np.percentile(a, 99))


def run(n_states: int = 2000, nmpc: bool = True) -> dict[str, Any]:
    from tsla_controllers.anfis.features import features_fn
    from tsla_controllers.anfis.grid_eval import grid_evaluator
    from tsla_controllers.anfis_controller import AnfisController
    from tsla_tools.analysis.roa.core import RoaPlant, law_factory, trial

    plant = RoaPlant(rate_hz=1000.0, substeps=1)
    lqr = law_factory("lqr", plant)()
    states = trial(plant, lqr, math.radians(10.0), 0.0, n_states / 1000.0).deviation
    model, source = _student()
    student = AnfisController(model)
    feats, slow = features_fn("trig"), grid_evaluator(model, compiled=False)
    assert feats is not None and slow is not None

    def python_student(t: float, x: Any) -> float:
        return slow(feats(x))

    laws: dict[str, Callable[[float, Any], float]] = {
        "lqr": lqr.compute, "student (C)": student.compute, "student (Python)": python_student}
    out: dict[str, Any] = {"states": len(states), "student": source, "laws": {}}
    for name, fn in laws.items():
        runs = [_times(fn, states) for _ in range(3)]
        out["laws"][name] = {"p50_us": statistics.median(r[0] for r in runs),
                             "p99_us": statistics.median(r[1] for r in runs)}
    if nmpc:
        law = law_factory("nmpc", RoaPlant())()
        p50, p99 = _times(law.compute, states[:100])
        out["laws"]["nmpc"] = {"p50_us": p50, "p99_us": p99}
    return out


def markdown(res: dict[str, Any]) -> str:
    rows = [f"| {name} | {v['p50_us']:.2f} | {v['p99_us']:.2f} | {v['p50_us'] / TICK_US:.4f} |"
            for name, v in res["laws"].items()]
    return "\n".join([
        f"Time per decision over {res['states']} states of an LQR run from 10 deg at 1 kHz; "
        f"the student: {res['student']}.", "",
        "| law | median [us] | p99 [us] | median / 1 ms tick |", "|---|---|---|---|", *rows])


def figures(res: dict[str, Any]) -> tuple[Any, ...]:
    from records import Figure

    laws = res["laws"]
    c, py = laws["student (C)"], laws["student (Python)"]
    return (Figure("32-rule student, decision median (C evaluation)", c["p50_us"], "us",
                   baseline=py["p50_us"], baseline_name="the same model in Python",
                   target=20.0, target_text="< 20 us", lower_is_better=True,
                   note="ratio: C / Python"),
            Figure("32-rule student, decision p99 (C evaluation)", c["p99_us"], "us",
                   baseline=TICK_US, baseline_name="the 1 ms tick of a 1 kHz loop",
                   lower_is_better=True))


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    result = run()
    print(markdown(result))
