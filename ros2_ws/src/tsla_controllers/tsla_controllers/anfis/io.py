"""ANFIS model files: the project's versioned JSON format and MATLAB ``.fis`` text files.

JSON (``"format": "tsla-anfis"``, ``"version": 1``)::

    {"format": "tsla-anfis", "version": 1, "name": "anfis", "type": "sugeno", "order": 1,
     "and_method": "prod", "defuzz_method": "wtaver",
     "inputs": [{"name": "x", "range": [lo, hi],
                 "mfs": [{"name": "in1mf1", "type": "gbellmf", "params": [a, b, c]}, ...]},
                ...],
     "output": {"name": "force", "range": [lo, hi]},
     "rules": [{"if": [1, 1, 2, 1], "then": [p_1, ..., p_n, r], "weight": 1.0}, ...],
     "metadata": {...free-form training metadata...}}

``"if"`` holds 1-based MF indices per input (0 = don't care); ``"then"`` the linear
consequent ``f = p . x + r``. Floats are written with ``repr`` precision, so a round trip
reproduces outputs exactly. Loading is validated (no pickle, no eval): a malformed,
truncated, mistyped or oversized (> :data:`MAX_FILE_BYTES`) file is refused with a
:class:`ModelFormatError` naming the file and the place in it.

MATLAB ``.fis`` (Fuzzy Logic Toolbox ``writefis``/``readfis``): ``[System]`` (``sugeno``,
``prod``/``probor``, ``prod``/``sum``, ``wtaver``), ``[Input<i>]`` with
``MF<k>='name':'gbellmf',[a b c]``, ``[Output1]`` with ``'linear'`` (``[p_1 ... p_n r]``) or
``'constant'`` (``[r]``) MFs, one per rule, and ``[Rules]`` lines
``i_1 ... i_n, o (weight) : connective``.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tsla_controllers.anfis.errors import AnfisError, ModelFileError, ModelFormatError
from tsla_controllers.anfis.membership import MF_TYPES, N_PARAMS
from tsla_controllers.anfis.model import AnfisModel

FORMAT_NAME = "tsla-anfis"
FORMAT_VERSION = 1
MAX_FILE_BYTES = 10 * 1024 * 1024
"""Model files larger than this (10 MiB) are refused."""


# --------------------------------------------------------------------------- file access
def _read_text(path: str | os.PathLike[str]) -> str:
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise ModelFileError(f"model file {str(p)!r} does not exist; check the path") from None
    except OSError as exc:
        raise ModelFileError(f"model file {str(p)!r} cannot be accessed: {exc}") from None
    if not p.is_file():
        raise ModelFileError(f"model file {str(p)!r} is not a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise ModelFormatError(f"{p}: file is {st.st_size} bytes, more than the "
                               f"{MAX_FILE_BYTES}-byte limit for a model file; is it the "
                               "right file?")
    try:
        with open(p, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ModelFileError(f"model file {str(p)!r} cannot be read: {exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ModelFormatError(f"{p}: file is more than the {MAX_FILE_BYTES}-byte limit")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ModelFormatError(f"{p}: not UTF-8 text (byte {exc.start}); a model file is "
                               "JSON or MATLAB .fis text") from None


def _write_text(path: str | os.PathLike[str], text: str) -> Path:
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    try:
        if p.parent and not p.parent.exists():
            p.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, p)
    except OSError as exc:
        raise ModelFileError(f"cannot write model file {str(p)!r}: {exc}") from None
    return p


# --------------------------------------------------------------------------- JSON
def model_to_dict(model: AnfisModel, metadata: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The JSON-ready dictionary of ``model`` (see the module docstring)."""
    n = model.n_inputs
    assert model.mf_names is not None and model.rule_weights is not None
    assert model.output_range is not None
    inputs = []
    for i in range(n):
        inputs.append({
            "name": model.input_names[i],
            "range": [float(v) for v in model.input_ranges[i]],
            "mfs": [{"name": model.mf_names[i][k], "type": model.mf_types[i],
                     "params": [float(v) for v in row]}
                    for k, row in enumerate(model.mf_params[i])],
        })
    rules = [{"if": [int(v) for v in model.rules[j]],
              "then": [float(v) for v in model.consequents[j]],
              "weight": float(model.rule_weights[j])} for j in range(model.n_rules)]
    return {"format": FORMAT_NAME, "version": FORMAT_VERSION, "name": model.name,
            "type": "sugeno", "order": model.order, "and_method": "prod",
            "defuzz_method": "wtaver", "inputs": inputs,
            "output": {"name": model.output_name,
                       "range": [float(v) for v in model.output_range]},
            "rules": rules, "metadata": dict(metadata or {})}


def save_model(model: AnfisModel, path: str | os.PathLike[str],
               metadata: Mapping[str, Any] | None = None) -> Path:
    """Write ``model`` (and training ``metadata``) as JSON; a ``.fis`` suffix writes MATLAB.

    The file is written atomically (temporary file, then rename). Returns the path.
    """
    if str(path).lower().endswith(".fis"):
        return export_fis(model, path)
    try:
        text = json.dumps(model_to_dict(model, metadata), indent=1, allow_nan=False,
                          default=_json_default)
    except (TypeError, ValueError) as exc:
        raise AnfisError(f"model or metadata cannot be written as JSON: {exc}") from None
    return _write_text(path, text + "\n")


def _json_default(obj: object) -> object:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


class _V:
    """Validation helpers producing messages ``<file>: <json path>: <problem>``."""

    def __init__(self, src: str) -> None:
        self.src = src

    def fail(self, where: str, msg: str) -> ModelFormatError:
        return ModelFormatError(f"{self.src}: {where}: {msg}")

    def get(self, obj: Mapping[str, Any], key: str, where: str) -> Any:
        if key not in obj:
            raise self.fail(where, f"missing key {key!r}")
        return obj[key]

    def obj(self, v: Any, where: str) -> Mapping[str, Any]:
        if not isinstance(v, dict):
            raise self.fail(where, f"expected an object, got {_tname(v)}")
        return v

    def lst(self, v: Any, where: str, n: int | None = None, min_n: int = 0) -> list[Any]:
        if not isinstance(v, list):
            raise self.fail(where, f"expected a list, got {_tname(v)}")
        if n is not None and len(v) != n:
            raise self.fail(where, f"expected {n} elements, got {len(v)}")
        if len(v) < min_n:
            raise self.fail(where, f"expected at least {min_n} elements, got {len(v)}")
        return v

    def num(self, v: Any, where: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(where, f"expected a number, got {_tname(v)} {v!r}")
        if not math.isfinite(float(v)):
            raise self.fail(where, f"expected a finite number, got {v!r}")
        return float(v)

    def int_(self, v: Any, where: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(where, f"expected an integer, got {_tname(v)} {v!r}")
        return int(v)

    def str_(self, v: Any, where: str) -> str:
        if not isinstance(v, str):
            raise self.fail(where, f"expected a string, got {_tname(v)} {v!r}")
        return v

    def nums(self, v: Any, where: str, n: int | None = None) -> list[float]:
        return [self.num(x, f"{where}[{k}]") for k, x in enumerate(self.lst(v, where, n))]


def _tname(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            int: "an integer", float: "a number", type(None): "null"}.get(type(v), type(v).__name__)


def model_from_dict(doc: Any, source: str = "<model>") -> tuple[AnfisModel, dict[str, Any]]:
    """Validate a decoded JSON document and build the model; returns ``(model, metadata)``."""
    v = _V(source)
    d = v.obj(doc, "top level")
    fmt = v.get(d, "format", "top level")
    if fmt != FORMAT_NAME:
        raise v.fail("format", f"expected {FORMAT_NAME!r}, got {fmt!r}; this is not a TS-LA "
                     "ANFIS model file (MATLAB .fis files need the .fis suffix)")
    ver = v.int_(v.get(d, "version", "top level"), "version")
    if ver != FORMAT_VERSION:
        raise v.fail("version", f"version {ver} is not supported (this program reads "
                     f"version {FORMAT_VERSION}); use a matching tsla release")
    if d.get("type", "sugeno") != "sugeno":
        raise v.fail("type", f"only 'sugeno' systems are supported, got {d.get('type')!r}")
    if d.get("and_method", "prod") != "prod":
        raise v.fail("and_method", f"only 'prod' is supported, got {d.get('and_method')!r}")
    if d.get("defuzz_method", "wtaver") != "wtaver":
        raise v.fail("defuzz_method",
                     f"only 'wtaver' is supported, got {d.get('defuzz_method')!r}")
    order = v.int_(d.get("order", 1), "order")
    if order not in (0, 1):
        raise v.fail("order", f"expected 0 or 1, got {order}")
    inputs = v.lst(v.get(d, "inputs", "top level"), "inputs", min_n=1)
    n = len(inputs)
    names, ranges, types, params, mf_names = [], [], [], [], []
    for i, inp_ in enumerate(inputs):
        w = f"inputs[{i}]"
        inp = v.obj(inp_, w)
        names.append(v.str_(v.get(inp, "name", w), f"{w}.name"))
        rng = v.nums(v.get(inp, "range", w), f"{w}.range", 2)
        if not rng[0] <= rng[1]:
            raise v.fail(f"{w}.range", f"min {rng[0]!r} is greater than max {rng[1]!r}")
        ranges.append(rng)
        mfs = v.lst(v.get(inp, "mfs", w), f"{w}.mfs", min_n=1)
        rows, mnames, itype = [], [], None
        for k, mf_ in enumerate(mfs):
            wk = f"{w}.mfs[{k}]"
            mf = v.obj(mf_, wk)
            t = v.str_(v.get(mf, "type", wk), f"{wk}.type")
            if t not in MF_TYPES:
                raise v.fail(f"{wk}.type", f"unsupported MF type {t!r}; use one of "
                             f"{list(MF_TYPES)}")
            if itype is not None and t != itype:
                raise v.fail(f"{wk}.type", f"{t!r} differs from {itype!r} of the other MFs of "
                             "this input; one type per input is supported")
            itype = t
            rows.append(v.nums(v.get(mf, "params", wk), f"{wk}.params", N_PARAMS[t]))
            mnames.append(v.str_(mf.get("name", f"in{i + 1}mf{k + 1}"), f"{wk}.name"))
        assert itype is not None
        types.append(itype)
        params.append(np.array(rows))
        mf_names.append(mnames)
    out = v.obj(v.get(d, "output", "top level"), "output")
    out_name = v.str_(v.get(out, "name", "output"), "output.name")
    out_range = v.nums(v.get(out, "range", "output"), "output.range", 2)
    rules_ = v.lst(v.get(d, "rules", "top level"), "rules", min_n=1)
    ante, cons, weights = [], [], []
    for j, r_ in enumerate(rules_):
        w = f"rules[{j}]"
        r = v.obj(r_, w)
        idx = [v.int_(x, f"{w}.if[{i}]") for i, x in enumerate(v.lst(v.get(r, "if", w),
                                                                        f"{w}.if", n))]
        for i, k in enumerate(idx):
            if not 0 <= k <= len(params[i]):
                raise v.fail(f"{w}.if[{i}]", f"MF index {k} is out of range: input {i} has "
                             f"{len(params[i])} MFs (1-based; 0 = don't care)")
        ante.append(idx)
        cons.append(v.nums(v.get(r, "then", w), f"{w}.then", n + 1))
        weights.append(v.num(r.get("weight", 1.0), f"{w}.weight"))
    meta = d.get("metadata", {})
    if not isinstance(meta, dict):
        raise v.fail("metadata", f"expected an object, got {_tname(meta)}")
    name = v.str_(d.get("name", "anfis"), "name")
    try:
        model = AnfisModel(names, np.array(ranges), types, params, np.array(ante),
                           np.array(cons), order=order, rule_weights=np.array(weights),
                           output_name=out_name, output_range=np.array(out_range), name=name,
                           mf_names=mf_names)
    except AnfisError as exc:
        raise ModelFormatError(f"{source}: {exc}") from None
    return model, meta


def read_model(path: str | os.PathLike[str]) -> tuple[AnfisModel, dict[str, Any]]:
    """Load a model and its metadata (JSON; a ``.fis`` suffix reads MATLAB, metadata empty).

    Raises
    ------
    ModelFormatError
        The file is malformed, truncated, mistyped or too big (the message says where).
    ModelFileError
        The file cannot be read.
    """
    if str(path).lower().endswith(".fis"):
        return import_fis(path), {}
    text = _read_text(path)
    if not text.strip():
        raise ModelFormatError(f"{path}: the file is empty; retrain or restore the model")

    def no_constants(c: str) -> None:
        raise ValueError(f"non-finite number {c} is not allowed")

    try:
        doc = json.loads(text, parse_constant=no_constants)
    except json.JSONDecodeError as exc:
        hint = (" (the file looks truncated)" if exc.pos >= len(text.rstrip()) - 1 else "")
        raise ModelFormatError(f"{path}: invalid JSON at line {exc.lineno} column {exc.colno}: "
                               f"{exc.msg}{hint}") from None
    except ValueError as exc:
        raise ModelFormatError(f"{path}: {exc}") from None
    return model_from_dict(doc, str(path))


def load_model(path: str | os.PathLike[str]) -> AnfisModel:
    """Load a model (JSON or, by suffix, MATLAB ``.fis``); see :func:`read_model`."""
    return read_model(path)[0]


# --------------------------------------------------------------------------- MATLAB .fis
def _fmt(v: float) -> str:
    f = float(v)
    return str(int(f)) if f.is_integer() and abs(f) < 1e15 else repr(f)


def _vec(vals: Any) -> str:
    return "[" + " ".join(_fmt(x) for x in vals) + "]"


def _q(s: str) -> str:
    if "'" in s or "\n" in s:
        raise AnfisError(f"name {s!r} cannot be written to a .fis file (quote or newline)")
    return f"'{s}'"


def fis_text(model: AnfisModel) -> str:
    """The MATLAB ``.fis`` text of ``model`` (one linear output MF per rule, like genfis1)."""
    assert model.mf_names is not None and model.output_range is not None
    assert model.rule_weights is not None
    n = model.n_inputs
    lines = ["[System]", f"Name={_q(model.name)}", "Type='sugeno'", "Version=2.0",
             f"NumInputs={n}", "NumOutputs=1", f"NumRules={model.n_rules}",
             "AndMethod='prod'", "OrMethod='probor'", "ImpMethod='prod'", "AggMethod='sum'",
             "DefuzzMethod='wtaver'", ""]
    for i in range(n):
        lines += [f"[Input{i + 1}]", f"Name={_q(model.input_names[i])}",
                  f"Range={_vec(model.input_ranges[i])}", f"NumMFs={model.n_mfs[i]}"]
        for k, row in enumerate(model.mf_params[i]):
            lines.append(f"MF{k + 1}={_q(model.mf_names[i][k])}:'{model.mf_types[i]}',"
                         f"{_vec(row)}")
        lines.append("")
    lines += ["[Output1]", f"Name={_q(model.output_name)}",
              f"Range={_vec(model.output_range)}", f"NumMFs={model.n_rules}"]
    for j, row in enumerate(model.consequents):
        if model.order == 0:
            lines.append(f"MF{j + 1}='out1mf{j + 1}':'constant',{_vec(row[n:])}")
        else:
            lines.append(f"MF{j + 1}='out1mf{j + 1}':'linear',{_vec(row)}")
    lines += ["", "[Rules]"]
    for j in range(model.n_rules):
        lines.append(" ".join(str(int(k)) for k in model.rules[j]) + f", {j + 1} "
                     f"({_fmt(model.rule_weights[j])}) : 1")
    return "\n".join(lines) + "\n"


def export_fis(model: AnfisModel, path: str | os.PathLike[str]) -> Path:
    """Write ``model`` as a MATLAB ``.fis`` file (``readfis`` opens it). Returns the path."""
    return _write_text(path, fis_text(model))


_SECTION = re.compile(r"^\[(\w+)\]$")
_KV = re.compile(r"^(\w+)\s*=\s*(.*)$")
_MF = re.compile(r"^'([^']*)'\s*:\s*'(\w+)'\s*,\s*\[([^\]]*)\]$")
_RULE = re.compile(r"^([-\d\s.]+),\s*([-\d\s.]+)\(\s*([^)]*)\)\s*:\s*(\d+)$")


def import_fis(path: str | os.PathLike[str]) -> AnfisModel:
    """Read a MATLAB ``.fis`` file (Sugeno, prod AND, wtaver, one output).

    Supported: ``gbellmf``, ``gaussmf``, ``trimf`` input MFs; ``linear`` and ``constant``
    output MFs (any mapping of rules to output MFs); rule weights; don't-care (0)
    antecedents. Refused with the line number: OR rules, negated antecedents, other MF
    types or methods.
    """
    text = _read_text(path)
    return parse_fis(text, str(path))


def parse_fis(text: str, source: str = "<fis>") -> AnfisModel:
    """Parse ``.fis`` text; see :func:`import_fis`."""
    sections: dict[str, list[tuple[int, str]]] = {}
    current: str | None = None
    for ln, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith(("%", "#")):
            continue
        m = _SECTION.match(line)
        if m:
            current = m.group(1)
            if current in sections:
                raise ModelFormatError(f"{source}: line {ln}: section [{current}] appears twice")
            sections[current] = []
            continue
        if current is None:
            raise ModelFormatError(f"{source}: line {ln}: {line!r} comes before any [Section]")
        sections[current].append((ln, line))

    def fail(ln: int | str, msg: str) -> ModelFormatError:
        where = f"line {ln}" if isinstance(ln, int) else ln
        return ModelFormatError(f"{source}: {where}: {msg}")

    def kv(sec: str) -> dict[str, tuple[int, str]]:
        if sec not in sections:
            raise fail(f"section [{sec}]", "missing (the file may be truncated)")
        out: dict[str, tuple[int, str]] = {}
        for ln, line in sections[sec]:
            m = _KV.match(line)
            if not m:
                raise fail(ln, f"expected Key=Value in [{sec}], got {line!r}")
            out[m.group(1)] = (ln, m.group(2).strip())
        return out

    def need(d: dict[str, tuple[int, str]], sec: str, key: str) -> tuple[int, str]:
        if key not in d:
            raise fail(f"section [{sec}]", f"missing {key}=")
        return d[key]

    def qstr(d: dict[str, tuple[int, str]], sec: str, key: str) -> str:
        ln, val = need(d, sec, key)
        if len(val) < 2 or val[0] != "'" or val[-1] != "'":
            raise fail(ln, f"{key} must be a quoted string like {key}='...', got {val!r}")
        return val[1:-1]

    def integer(d: dict[str, tuple[int, str]], sec: str, key: str, lo: int = 0) -> int:
        ln, val = need(d, sec, key)
        try:
            iv = int(val)
        except ValueError:
            raise fail(ln, f"{key} must be an integer, got {val!r}") from None
        if iv < lo:
            raise fail(ln, f"{key}={iv} must be >= {lo}")
        return iv

    def floats(ln: int, s: str, what: str) -> list[float]:
        parts = [p for p in re.split(r"[\s,]+", s.strip()) if p]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            raise fail(ln, f"{what}: {s!r} is not a list of numbers") from None
        if not all(math.isfinite(x) for x in vals):
            raise fail(ln, f"{what}: {s!r} contains non-finite numbers")
        return vals

    def vector(d: dict[str, tuple[int, str]], sec: str, key: str, n: int) -> list[float]:
        ln, val = need(d, sec, key)
        if not (val.startswith("[") and val.endswith("]")):
            raise fail(ln, f"{key} must be [numbers], got {val!r}")
        vals = floats(ln, val[1:-1], key)
        if len(vals) != n:
            raise fail(ln, f"{key} needs {n} numbers, got {len(vals)}")
        return vals

    system = kv("System")
    expect = {"Type": "sugeno", "AndMethod": "prod", "DefuzzMethod": "wtaver"}
    for key, want in expect.items():
        got = qstr(system, "System", key)
        if got != want:
            raise fail(system[key][0], f"{key}={got!r} is not supported; this reader needs "
                       f"{key}='{want}' (MATLAB ANFIS systems use it)")
    for key, want in {"ImpMethod": "prod", "AggMethod": "sum"}.items():
        if key in system and qstr(system, "System", key) != want:
            raise fail(system[key][0], f"{key}={qstr(system, 'System', key)!r} is not "
                       f"supported; use {key}='{want}'")
    name = qstr(system, "System", "Name") if "Name" in system else "anfis"
    n = integer(system, "System", "NumInputs", 1)
    n_out = integer(system, "System", "NumOutputs", 1)
    if n_out != 1:
        raise fail(system["NumOutputs"][0], f"NumOutputs={n_out}: only one output is supported")
    n_rules = integer(system, "System", "NumRules", 1)

    names, ranges, types, params, mf_names = [], [], [], [], []
    for i in range(1, n + 1):
        sec = f"Input{i}"
        d = kv(sec)
        names.append(qstr(d, sec, "Name"))
        ranges.append(vector(d, sec, "Range", 2))
        m_i = integer(d, sec, "NumMFs", 1)
        rows, mnames, itype = [], [], None
        for k in range(1, m_i + 1):
            ln, val = need(d, sec, f"MF{k}")
            mm = _MF.match(val)
            if not mm:
                raise fail(ln, f"MF{k} must look like 'name':'gbellmf',[a b c], got {val!r}")
            t = mm.group(2)
            if t not in MF_TYPES:
                raise fail(ln, f"MF type {t!r} is not supported; use one of {list(MF_TYPES)}")
            if itype is not None and t != itype:
                raise fail(ln, f"MF type {t!r} differs from {itype!r} of input {i}'s other "
                           "MFs; one type per input is supported")
            itype = t
            vals = floats(ln, mm.group(3), f"MF{k} parameters")
            if len(vals) != N_PARAMS[t]:
                raise fail(ln, f"{t} needs {N_PARAMS[t]} parameters, got {len(vals)}")
            rows.append(vals)
            mnames.append(mm.group(1))
        assert itype is not None
        types.append(itype)
        params.append(np.array(rows))
        mf_names.append(mnames)

    d = kv("Output1")
    out_name = qstr(d, "Output1", "Name")
    out_range = vector(d, "Output1", "Range", 2)
    m_out = integer(d, "Output1", "NumMFs", 1)
    out_mfs: list[list[float]] = []
    any_linear = False
    for k in range(1, m_out + 1):
        ln, val = need(d, "Output1", f"MF{k}")
        mm = _MF.match(val)
        if not mm:
            raise fail(ln, f"MF{k} must look like 'name':'linear',[p1 ... pn r], got {val!r}")
        t = mm.group(2)
        vals = floats(ln, mm.group(3), f"MF{k} parameters")
        if t == "linear":
            if len(vals) != n + 1:
                raise fail(ln, f"linear output MF needs {n + 1} coefficients (inputs + 1), "
                           f"got {len(vals)}")
            any_linear = True
            out_mfs.append(vals)
        elif t == "constant":
            if len(vals) != 1:
                raise fail(ln, f"constant output MF needs 1 value, got {len(vals)}")
            out_mfs.append([0.0] * n + vals)
        else:
            raise fail(ln, f"output MF type {t!r} is not supported (use linear or constant)")

    if "Rules" not in sections:
        raise fail("section [Rules]", "missing (the file may be truncated)")
    ante, cons, weights = [], [], []
    for ln, line in sections["Rules"]:
        mm = _RULE.match(line)
        if not mm:
            raise fail(ln, f"rule must look like '1 2, 3 (1) : 1', got {line!r}")
        try:
            idx = [int(float(v)) for v in mm.group(1).split()]
            outs = [int(float(v)) for v in mm.group(2).split()]
            weight = float(mm.group(3))
        except ValueError:
            raise fail(ln, f"rule {line!r} has a non-numeric field") from None
        conn = int(mm.group(4))
        if len(idx) != n or len(outs) != 1:
            raise fail(ln, f"rule needs {n} antecedent indices and 1 consequent, got "
                       f"{len(idx)} and {len(outs)}")
        if conn != 1 and n > 1:
            raise fail(ln, f"connective {conn} (OR) is not supported; ANFIS rules use AND (1)")
        if any(k < 0 for k in idx):
            raise fail(ln, "negated antecedents (negative MF indices) are not supported")
        for i, k in enumerate(idx):
            if k > len(params[i]):
                raise fail(ln, f"MF index {k} of input {i + 1} is out of range 0..{len(params[i])}")
        if not 1 <= outs[0] <= m_out:
            raise fail(ln, f"output MF index {outs[0]} is out of range 1..{m_out}")
        if not (math.isfinite(weight) and weight >= 0):
            raise fail(ln, f"rule weight {weight!r} must be finite and >= 0")
        ante.append(idx)
        cons.append(out_mfs[outs[0] - 1])
        weights.append(weight)
    if len(ante) != n_rules:
        raise fail(system["NumRules"][0], f"NumRules={n_rules} but [Rules] has {len(ante)} "
                   "rules (the file may be truncated)")
    try:
        return AnfisModel(names, np.array(ranges), types, params, np.array(ante),
                          np.array(cons), order=1 if any_linear else 0,
                          rule_weights=np.array(weights), output_name=out_name,
                          output_range=np.array(out_range), name=name, mf_names=mf_names)
    except AnfisError as exc:
        raise ModelFormatError(f"{source}: {exc}") from None


read_fis = import_fis
"""Alias of :func:`import_fis` (MATLAB's ``readfis`` name)."""
write_fis = export_fis
"""Alias of :func:`export_fis` (MATLAB's ``writefis`` name)."""
