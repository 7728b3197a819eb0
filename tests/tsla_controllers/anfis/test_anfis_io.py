"""Model files: JSON and MATLAB .fis round trips, and refusal of bad files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tsla_controllers.anfis import (
    MAX_FILE_BYTES,
    MAX_JSON_DEPTH,
    ModelFileError,
    ModelFormatError,
    read_fis,
    read_model,
    save_model,
    train_anfis,
    write_fis,
)
from tsla_controllers.anfis.io.fis_format import fis_text
from tsla_controllers.anfis.io.json_format import model_to_dict


@pytest.fixture(scope="module")
def trained():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (120, 4))
    y = np.sin(X[:, 0]) + X[:, 1] * X[:, 2] - 0.5 * X[:, 3]
    res = train_anfis(X, y, epochs=6, step_size=0.05,
                      input_names=["x", "xdot", "phi", "phidot"], output_name="force")
    return res.model, rng.uniform(-1.2, 1.2, (300, 4))


def test_json_round_trip_reproduces_outputs(tmp_path: Path, trained) -> None:
    model, Xt = trained
    meta = {"source": ["a.mcap"], "n_train": 120, "epochs": 6, "errors": [0.1, 0.05]}
    path = save_model(model, tmp_path / "m.json", metadata=meta)
    doc = json.loads(path.read_text())
    assert doc["format"] == "tsla-anfis" and doc["version"] == 1
    assert [i["name"] for i in doc["inputs"]] == ["x", "xdot", "phi", "phidot"]
    assert doc["inputs"][0]["mfs"][0]["type"] == "gbellmf" and len(doc["rules"]) == 16
    loaded, meta2 = read_model(path)
    assert meta2 == meta
    np.testing.assert_allclose(loaded.evaluate(Xt), model.evaluate(Xt), rtol=0, atol=1e-12)
    assert loaded.input_names == model.input_names and loaded.output_name == "force"
    np.testing.assert_array_equal(loaded.consequents, model.consequents)


def test_fis_round_trip_reproduces_outputs(tmp_path: Path, trained) -> None:
    model, Xt = trained
    path = write_fis(model, tmp_path / "m.fis")
    text = path.read_text()
    assert text.startswith("[System]\nName='anfis'\nType='sugeno'\n")
    for line in ("NumInputs=4", "NumRules=16", "AndMethod='prod'", "OrMethod='probor'",
                 "DefuzzMethod='wtaver'", "[Input4]", "[Output1]", "NumMFs=16", "[Rules]",
                 "1 1 1 1, 1 (1) : 1", "2 2 2 2, 16 (1) : 1"):
        assert line in text.splitlines(), line
    assert "MF1='in1mf1':'gbellmf',[" in text and "MF1='out1mf1':'linear',[" in text
    loaded = read_fis(path)
    np.testing.assert_allclose(loaded.evaluate(Xt), model.evaluate(Xt), rtol=0, atol=1e-12)
    assert read_model(path).model.n_rules == 16  # read_model dispatches on the suffix
    assert save_model(loaded, tmp_path / "again.fis").read_text() == text
    # and the .fis of the re-imported model is identical
    assert fis_text(loaded) == text


def test_zero_order_round_trips(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (50, 2))
    m = train_anfis(X, X[:, 0] - X[:, 1] ** 2, epochs=2, order=0).model
    text = write_fis(m, tmp_path / "z.fis").read_text()
    assert "'constant',[" in text
    for path in (tmp_path / "z.fis", save_model(m, tmp_path / "z.json")):
        back = read_model(path).model
        assert back.order == 0
        np.testing.assert_allclose(back.evaluate(X), m.evaluate(X), atol=1e-12)


MATLAB_FIS = """[System]
Name='sugfis'
Type='sugeno'
Version=2.0
NumInputs=1
NumOutputs=1
NumRules=2
AndMethod='prod'
OrMethod='probor'
ImpMethod='prod'
AggMethod='sum'
DefuzzMethod='wtaver'

[Input1]
Name='input'
Range=[-5 5]
NumMFs=2
MF1='low':'gaussmf',[4 -5]
MF2='high':'gaussmf',[4 5]

[Output1]
Name='output'
Range=[0 1]
NumMFs=2
MF1='line1':'linear',[-1 -1]
MF2='line2':'constant',[0.5]

[Rules]
1, 1 (0.5) : 1
2, 2 (1) : 1
"""


def test_a_matlab_fis_runs_here(tmp_path: Path) -> None:
    path = tmp_path / "sugfis.fis"
    path.write_text(MATLAB_FIS)
    m = read_fis(path)
    x = 1.0
    w1 = 0.5 * math.exp(-((x + 5) ** 2) / 32)
    w2 = 1.0 * math.exp(-((x - 5) ** 2) / 32)
    want = (w1 * (-x - 1) + w2 * 0.5) / (w1 + w2)
    assert m.evaluate([[x]])[0] == pytest.approx(want, rel=1e-14)
    assert m.evaluate_one([x]) == pytest.approx(want, rel=1e-14)
    assert m.mf_names == [["low", "high"]] and m.order == 1


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def good_doc(trained) -> dict:
    return model_to_dict(trained[0], {"x": 1})


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.update(format="other"), "format: expected 'tsla-anfis'"),
    (lambda d: d.update(version=2), "version 2 is not supported"),
    (lambda d: d["inputs"][1]["mfs"][0].update(params=[1.0, "2", 3.0]),
     r"inputs\[1\]\.mfs\[0\]\.params\[1\]: expected a number, got a string '2'"),
    (lambda d: d["inputs"][0]["mfs"][1].update(params=[1.0, 2.0]),
     r"inputs\[0\]\.mfs\[1\]\.params: expected 3 elements, got 2"),
    (lambda d: d["inputs"][2]["mfs"][0].update(type="sigmf"),
     r"inputs\[2\]\.mfs\[0\]\.type: unsupported MF type 'sigmf'"),
    (lambda d: d["rules"][3].pop("then"), r"rules\[3\]: missing key 'then'"),
    (lambda d: d["rules"][5].update({"if": [1, 1, 3, 1]}),
     r"rules\[5\]\.if\[2\]: MF index 3 is out of range"),
    (lambda d: d["rules"][0].update({"then": [0, 0, 0, 0]}),
     r"rules\[0\]\.then: expected 5 elements, got 4"),
    (lambda d: d.update(inputs={}), "inputs: expected a list, got an object"),
    (lambda d: d["output"].update(range=[0, True]), r"output\.range\[1\]: expected a number"),
    (lambda d: d["inputs"][0]["mfs"][0].update(params=[0.0, 2.0, 1.0]), "width a must be"),
    (lambda d: d["inputs"][0]["mfs"][0].update(params=[10**400, 2.0, 1.0]),
     r"inputs\[0\]\.mfs\[0\]\.params\[0\]: expected a number within .*401 digits"),
    (lambda d: d["inputs"][1].update(range=[-(10**400), 1.0]),
     r"inputs\[1\]\.range\[0\]: expected a number within .*401 digits"),
])
def test_malformed_json_models_are_refused(tmp_path: Path, trained, mutate, message) -> None:
    doc = good_doc(trained)
    mutate(doc)
    p = write(tmp_path, "bad.json", json.dumps(doc))
    with pytest.raises(ModelFormatError, match=message) as exc:
        read_model(p)
    assert str(p) in str(exc.value)


def test_truncated_nan_empty_oversized_and_missing_files(tmp_path: Path, trained) -> None:
    text = json.dumps(good_doc(trained), indent=1)
    p = write(tmp_path, "cut.json", text[: len(text) // 2])
    with pytest.raises(ModelFormatError, match=r"invalid JSON at line \d+ .*truncated"):
        read_model(p)
    p = write(tmp_path, "nan.json", text.replace('"weight": 1.0', '"weight": NaN', 1))
    with pytest.raises(ModelFormatError, match="non-finite number NaN"):
        read_model(p)
    with pytest.raises(ModelFormatError, match="empty"):
        read_model(write(tmp_path, "empty.json", ""))
    with pytest.raises(ModelFormatError, match="top level: expected an object, got a list"):
        read_model(write(tmp_path, "list.json", "[1, 2]"))
    big = tmp_path / "big.json"
    with open(big, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(ModelFormatError, match="more than the 10485760-byte limit"):
        read_model(big)
    with pytest.raises(ModelFileError, match="does not exist"):
        read_model(tmp_path / "nope.json")
    binary = tmp_path / "bin.json"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ModelFormatError, match="not UTF-8"):
        read_model(binary)


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.split("[Rules]")[0], r"section \[Rules\]: missing .*truncated"),
    (lambda t: t.replace("2, 2 (1) : 1\n", ""), "NumRules=2 but .Rules. has 1 rules"),
    (lambda t: t.replace("'gaussmf',[4 5]", "'sigmf',[4 5]"), "line 19: MF type 'sigmf'"),
    (lambda t: t.replace("'gaussmf',[4 5]", "'gaussmf',[4 x]"), "line 19: MF2 parameters"),
    (lambda t: t.replace("Type='sugeno'", "Type='mamdani'"), "line 3: Type='mamdani'"),
    (lambda t: t.replace("[-1 -1]", "[-1 -1 2]"), "line 25: linear output MF needs 2"),
    (lambda t: t.replace("2, 2 (1) : 1", "-2, 2 (1) : 1"), "negated"),
    (lambda t: t.replace("2, 2 (1) : 1", "2, 3 (1) : 1"), "output MF index 3"),
    (lambda t: t.replace("NumInputs=1", "NumInputs=one"), "NumInputs must be an integer"),
    (lambda t: t.replace("[Input1]", "[Input7]"), r"section \[Input1\]: missing"),
    (lambda t: t.replace("2, 2 (1) : 1", "2, 1" + "0" * 400 + " (1) : 1"),
     "not a number in range"),
])
def test_malformed_fis_files_are_refused(tmp_path: Path, edit, message) -> None:
    p = write(tmp_path, "bad.fis", edit(MATLAB_FIS))
    with pytest.raises(ModelFormatError, match=message) as exc:
        read_fis(p)
    assert str(p) in str(exc.value)


def test_deeply_nested_json_is_refused_without_recursion(tmp_path: Path) -> None:
    # 400 KB of [[[[...]]]]: under the size cap, far deeper than the parser's recursion
    depth = 200_000
    p = write(tmp_path, "deep.json", "[" * depth + "]" * depth)
    assert p.stat().st_size < MAX_FILE_BYTES
    with pytest.raises(ModelFormatError,
                       match=rf"deep.json: line 1 column {MAX_JSON_DEPTH + 1}: nesting deeper "
                             rf"than {MAX_JSON_DEPTH} levels") as exc:
        read_model(p)
    assert str(p) in str(exc.value)
    # brackets inside strings do not count: this file gets past the depth check
    doc = json.dumps({"format": "tsla-anfis", "note": "[[[[\\\"" * 100})
    with pytest.raises(ModelFormatError, match="missing key 'version'"):
        read_model(write(tmp_path, "strings.json", doc))


def test_anfis_controller_refuses_a_deep_file_with_its_path(tmp_path: Path) -> None:
    from tsla_controllers.anfis_controller import AnfisController

    p = write(tmp_path, "deep.json", "{\"a\": " * 5000 + "1" + "}" * 5000)
    with pytest.raises(ModelFormatError, match="nesting deeper"):
        AnfisController.from_file(p)
