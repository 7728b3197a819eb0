"""Model files that parse but cannot control: refused with the file, the field or rule and
the allowed range (rule weights outside [0, 1] or all 0, a gaussmf width whose square
underflows, no rule firing anywhere in the input ranges, a non-finite output); a valid
model that is slow to evaluate loads with one warning line naming the file and its cost
against the loop period. Each refusal also from the CLI, before anything starts."""

from __future__ import annotations

import json
import logging
import math
import re
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from tsla_controllers.anfis import ModelFormatError, read_fis, read_model, save_model
from tsla_controllers.anfis.errors import AnfisError
from tsla_controllers.anfis.io.checks import cost_warning, probe_points
from tsla_controllers.anfis.model import AnfisModel, genfis_grid

TSLA = str(Path(sys.executable).with_name("tsla"))
SWEEP = """\
name: tiny
mode: grid
parameters:
  model.pole_mass: {scale: [0.5, 1.5], count: 2}
controllers: [anfis]
duration: 2.0
"""


def base_model(n_mfs: int = 2) -> AnfisModel:
    X = np.random.default_rng(0).uniform(-1.0, 1.0, (50, 4))
    model = genfis_grid(X, n_mfs, "gbellmf", input_names=["x", "xdot", "phi", "phidot"])
    model.consequents[:] = np.random.default_rng(1).normal(size=model.consequents.shape)
    return model


def json_doc(tmp_path: Path) -> dict:
    return json.loads(save_model(base_model(), tmp_path / "good.json").read_text())


def with_json(tmp_path: Path, edit: Callable[[dict], None]) -> Path:
    doc = json_doc(tmp_path)
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    return path


def every_mf(edit: Callable[[dict], None]) -> Callable[[dict], None]:
    def apply(doc: dict) -> None:
        for inp in doc["inputs"]:
            for mf in inp["mfs"]:
                edit(mf)
    return apply


def to_gauss(mf: dict) -> None:
    mf.update(type="gaussmf", params=[1e-300, mf["params"][2]])


JSON_CASES = {
    "all weights 0": (lambda d: [r.update(weight=0.0) for r in d["rules"]],
                      r"rules\[\*\]\.weight: every rule weight is 0"),
    "weights of 1e308": (lambda d: [r.update(weight=1e308) for r in d["rules"]],
                         r"rules\[0\]\.weight: rule weight 1e\+308 is outside \[0, 1\]"),
    "a negative weight": (lambda d: d["rules"][3].update(weight=-0.5),
                          r"rules\[3\]\.weight: rule weight -0.5 is outside \[0, 1\]"),
    "a weight of 2": (lambda d: d["rules"][15].update(weight=2),
                      r"rules\[15\]\.weight: rule weight 2.0 is outside \[0, 1\]"),
    "gbellmf widths of 1e-300": (
        every_mf(lambda mf: mf["params"].__setitem__(0, 1e-300)),
        r"no rule fires at any of 1024 points .* the constant 0.5 \(the middle of the output "
        r"range\) everywhere; the narrowest MF is input 1 \(x\) MF 1, width 1e-300"),
    "gaussmf widths of 1e-300": (
        every_mf(to_gauss),
        r"inputs\[0\]\.mfs\[0\]\.params: gaussmf sigma 1e-300 is so small that sigma\^2 "
        r"underflows to 0"),
    "consequents past the float range": (
        lambda d: [r.update(then=[1e308] * 5) for r in d["rules"]],
        r"the model's output is (inf|nan) at x=.*out of the float range"),
}


@pytest.mark.parametrize("case", list(JSON_CASES))
def test_a_json_model_that_cannot_control_is_refused_naming_the_field(
        tmp_path: Path, case: str) -> None:
    edit, message = JSON_CASES[case]
    path = with_json(tmp_path, edit)
    with pytest.raises(ModelFormatError, match=message) as exc:
        read_model(path)
    assert str(exc.value).startswith(f"{path}: ")


def fis_with(tmp_path: Path, edit: Callable[[str], str]) -> Path:
    text = (save_model(base_model(), tmp_path / "good.fis")).read_text()
    path = tmp_path / "bad.fis"
    path.write_text(edit(text))
    return path


def rules_line(text: str, j: int) -> int:
    """1-based line number of rule ``j`` (1-based) in ``text``."""
    lines = text.splitlines()
    return lines.index("[Rules]") + 1 + j


FIS_CASES = {
    "a weight of 2": (lambda t: t.replace(", 4 (1) : 1", ", 4 (2) : 1"), 4,
                      r"rule 4: rule weight 2.0 is outside \[0, 1\]"),
    "a negative weight": (lambda t: t.replace(", 7 (1) : 1", ", 7 (-0.25) : 1"), 7,
                          r"rule 7: rule weight -0.25 is outside \[0, 1\]"),
    "weights of 1e308": (lambda t: t.replace(" (1) : 1", " (1e308) : 1"), 1,
                         r"rule 1: rule weight 1e\+308 is outside"),
    "all weights 0": (lambda t: t.replace(" (1) : 1", " (0) : 1"), None,
                      r"\[Rules\]: every rule weight is 0"),
    "gbellmf widths of 1e-300": (
        lambda t: re.sub(r"'gbellmf',\[[^ ]+ ", "'gbellmf',[1e-300 ", t), None,
        r"no rule fires at any of 1024 points"),
}


@pytest.mark.parametrize("case", list(FIS_CASES))
def test_a_fis_model_that_cannot_control_is_refused_naming_the_line(
        tmp_path: Path, case: str) -> None:
    edit, rule, message = FIS_CASES[case]
    path = fis_with(tmp_path, edit)
    with pytest.raises(ModelFormatError, match=message) as exc:
        read_fis(path)
    text = str(exc.value)
    assert text.startswith(f"{path}: ")
    if rule is not None:
        assert text.startswith(f"{path}: line {rules_line(path.read_text(), rule)}: rule {rule}:")


def test_a_weight_in_the_range_loads_and_weighs_its_rule(tmp_path: Path) -> None:
    # one rule at weight 0.5 (the edge weights 0 and 1 load too); its firing strength is
    # halved, as in a hand evaluation of the rule sum
    model = base_model()

    def halve_and_drop(d: dict) -> None:
        d["rules"][0].update(weight=0.5)
        d["rules"][1].update(weight=0.0)

    path = with_json(tmp_path, halve_and_drop)
    loaded = read_model(path).model
    x = np.array([0.1, -0.2, 0.3, 0.05])
    fw = model.forward(x[None, :])
    w = fw.w[0].copy()
    w[0] *= 0.5
    w[1] = 0.0
    want = float(w @ fw.f[0] / w.sum())
    assert loaded.evaluate_one(x) == pytest.approx(want, rel=1e-12)


def test_a_model_is_never_written_with_weights_its_reader_refuses(tmp_path: Path) -> None:
    model = base_model()
    assert model.rule_weights is not None
    model.rule_weights[2] = 1.5
    for name in ("m.json", "m.fis"):
        with pytest.raises(AnfisError, match=r"rule 3: rule weight 1.5 is outside \[0, 1\]"):
            save_model(model, tmp_path / name)
        assert not (tmp_path / name).exists()


def test_one_very_narrow_mf_evaluates_as_zero_membership_without_overflow() -> None:
    # (x - c)/a = 3e99 squares to 9e198, whose square overflows a Python float: the
    # membership is 0 (numpy's path), so only the wide MF's rule fires: y = its consequent
    model = AnfisModel(["x"], np.array([[-1.0, 1.0]]), ["gbellmf"],
                       [np.array([[1e-100, 2.0, 0.0], [1.0, 2.0, 0.5]])], np.array([[1], [2]]),
                       np.array([[0.0, 1.0], [0.0, 2.0]]))
    assert model.evaluate_one([0.3]) == 2.0
    with np.errstate(over="ignore", divide="ignore"):
        assert model.evaluate([[0.3]])[0] == 2.0
    # a negative slope b: 0 ** -2 at the centre is a division by zero; numpy gives inf
    model = AnfisModel(["x"], np.array([[-1.0, 1.0]]), ["gbellmf"],
                       [np.array([[0.5, -2.0, 0.0], [1.0, 2.0, 0.5]])], np.array([[1], [2]]),
                       np.array([[0.0, 1.0], [0.0, 2.0]]))
    with np.errstate(over="ignore", divide="ignore"):
        assert model.evaluate_one([0.0]) == 2.0 == model.evaluate([[0.0]])[0]


def test_probe_points_cover_the_input_ranges() -> None:
    model = base_model()
    X = probe_points(model)
    lo, hi = model.input_ranges[:, 0], model.input_ranges[:, 1]
    assert len(X) == 1024 and np.all(X >= lo) and np.all(X <= hi)
    np.testing.assert_array_equal(X[0], 0.5 * (lo + hi))
    assert np.all(X.max(axis=0) - X.min(axis=0) > 0.9 * (hi - lo))


def test_the_cost_warning_compares_the_measured_time_with_the_loop_period() -> None:
    small, slow = base_model(2), base_model(8)  # 16 and 4096 rules
    assert cost_warning(small, "small.json", rate_hz=1e9) is None  # too few rules to time
    line = cost_warning(slow, "slow.json", rate_hz=1e9)  # 1 ns period: every model is slow
    assert line is not None
    assert line.startswith("warning: slow.json: 4096 rules take about ")
    assert "ms per evaluation here" in line and "of a 1e+09 Hz loop" in line
    assert cost_warning(slow, "slow.json", rate_hz=1e-3) is None  # a 1000 s period
    # the figure is the time one evaluation takes (timed here independently, best of 5)
    figure = float(re.search(r"about ([\d.e+-]+) ms", line).group(1)) * 1e-3  # type: ignore[union-attr]
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        slow.evaluate_one([0.1, 0.2, 0.3, 0.4])
        best = min(best, time.perf_counter() - t0)
    assert best / 10 < figure < best * 10


def test_a_slow_model_loads_with_one_warning_line(tmp_path: Path,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    path = save_model(base_model(8), tmp_path / "slow.fis")
    with caplog.at_level(logging.WARNING):
        model = read_model(path).model
    assert model.n_rules == 4096
    lines = [r.getMessage() for r in caplog.records]
    if lines:  # this machine evaluates 4096 rules in under 1 ms: no warning is right
        assert len(lines) == 1 and lines[0].startswith(f"warning: {path}: 4096 rules")
        assert "5 ms period of a 200 Hz loop" in lines[0]
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        read_model(save_model(base_model(2), tmp_path / "paper.json"))
    assert caplog.records == []


# ----------------------------------------------------------------------------- the CLI
def bad_files(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    out: dict[str, tuple[Path, str]] = {}
    for case in ("all weights 0", "a negative weight", "gbellmf widths of 1e-300",
                 "gaussmf widths of 1e-300"):
        edit, _ = JSON_CASES[case]
        sub = tmp_path / case.replace(" ", "_")
        sub.mkdir()
        out[case] = (with_json(sub, edit), {
            "all weights 0": "rules[*].weight: every rule weight is 0",
            "a negative weight": "rules[3].weight: rule weight -0.5 is outside [0, 1]",
            "gbellmf widths of 1e-300": "no rule fires at any of 1024 points",
            "gaussmf widths of 1e-300": "inputs[0].mfs[0].params: gaussmf sigma 1e-300",
        }[case])
    sub = tmp_path / "fis"
    sub.mkdir()
    out["a fis weight of 1e308"] = (fis_with(sub, FIS_CASES["weights of 1e308"][0]),
                                    "rule 1: rule weight 1e+308 is outside [0, 1]")
    return out


def one_line_refusal(run: subprocess.CompletedProcess[str], path: Path, words: str) -> None:
    lines = [ln for ln in run.stderr.splitlines() if ln.strip()]
    assert run.returncode == 2, run.stdout + run.stderr
    assert "Traceback" not in run.stderr and len(lines) == 1, run.stderr
    assert f"{path}: " in lines[0] and words in lines[0], lines[0]


@pytest.mark.slow
@pytest.mark.parametrize("command", ["up", "sweep"])
def test_the_cli_refuses_each_useless_model_before_anything_starts(
        tmp_path: Path, command: str) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(SWEEP)
    for case, (path, words) in bad_files(tmp_path).items():
        logs, out = tmp_path / f"logs_{len(case)}", tmp_path / f"out_{len(case)}"
        if command == "up":
            args = ["up", "--anfis-model", str(path), "--duration", "1", "--log-dir", str(logs)]
        else:
            args = ["sweep", str(spec), "--anfis", str(path), "--out", str(out)]
        run = subprocess.run([TSLA, *args], capture_output=True, text=True, timeout=120)
        one_line_refusal(run, path, words)
        assert not out.exists() and not (logs.exists() and any(logs.iterdir())), case


@pytest.mark.slow
@pytest.mark.ros
def test_tsla_up_warns_of_a_slow_model_and_runs_it(tmp_path: Path) -> None:
    path = save_model(base_model(8), tmp_path / "slow.json")
    if cost_warning(read_model(path).model, str(path)) is None:
        pytest.skip("this machine evaluates 4096 rules within a fifth of 5 ms")
    run = subprocess.run([TSLA, "up", "--anfis-model", str(path), "--controller", "anfis",
                          "--mode", "lockstep", "--duration", "0.05", "--log-dir",
                          str(tmp_path / "logs")], capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stderr
    warned = [ln for ln in run.stderr.splitlines() if ln.startswith("warning: ")]
    assert len(warned) == 1 and warned[0].startswith(f"warning: {path}: 4096 rules take about")
    assert "5 ms period of a 200 Hz loop" in warned[0]


def test_a_json_key_given_twice_is_refused_and_a_byte_order_mark_is_read(tmp_path: Path) -> None:
    good = save_model(base_model(), tmp_path / "good.json")
    text = good.read_text().replace('"weight": 1.0', '"weight": 1.0, "weight": 0.5', 1)
    dup = tmp_path / "dup.json"
    dup.write_text(text)
    with pytest.raises(ModelFormatError, match="key 'weight' appears twice in one object"):
        read_model(dup)
    fis = save_model(base_model(), tmp_path / "m.fis")
    bom = tmp_path / "bom.fis"
    bom.write_bytes(b"\xef\xbb\xbf" + fis.read_bytes())  # as Windows editors save it
    X = probe_points(base_model())[:50]
    np.testing.assert_array_equal(read_model(bom).model.evaluate(X), base_model().evaluate(X))


def test_a_model_under_the_other_format_s_suffix_is_named_as_such(tmp_path: Path) -> None:
    as_fis = tmp_path / "m.fis"
    as_fis.write_text(save_model(base_model(), tmp_path / "m.json").read_text())
    with pytest.raises(ModelFormatError, match="looks like a TS-LA JSON model: give it the "
                                               r"\.json suffix"):
        read_model(as_fis)
    as_json = tmp_path / "f.json"
    as_json.write_text(save_model(base_model(), tmp_path / "f.fis").read_text())
    with pytest.raises(ModelFormatError, match=r"looks like a MATLAB \.fis file"):
        read_model(as_json)
