"""MATLAB ``.fis`` text (Fuzzy Logic Toolbox ``writefis``/``readfis``) for ANFIS models.

``[System]`` (``sugeno``, ``prod``/``probor``, ``prod``/``sum``, ``wtaver``), ``[Input<i>]``
with ``MF<k>='name':'gbellmf',[a b c]``, ``[Output1]`` with ``'linear'`` (``[p_1 ... p_n
r]``) or ``'constant'`` (``[r]``) MFs, one per rule, and ``[Rules]`` lines
``i_1 ... i_n, o (weight) : connective``. Numbers are written in MATLAB syntax with
``repr`` precision (integers without a decimal point), so a round trip is exact.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable

import numpy as np

from tsla_controllers.anfis.errors import AnfisError, ModelFormatError
from tsla_controllers.anfis.io.checks import (
    all_zero_problem,
    mf_problem,
    probe_problem,
    weight_problem,
)
from tsla_controllers.anfis.membership import MF_TYPES, N_PARAMS
from tsla_controllers.anfis.model import AnfisModel


def _fmt(v: float) -> str:
    f = float(v)
    return str(int(f)) if f.is_integer() and abs(f) < 1e15 else repr(f)


def _vec(vals: Iterable[float]) -> str:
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


_SECTION = re.compile(r"^\[(\w+)\]$")
_KV = re.compile(r"^(\w+)\s*=\s*(.*)$")
_MF = re.compile(r"^'([^']*)'\s*:\s*'(\w+)'\s*,\s*\[([^\]]*)\]$")
_RULE = re.compile(r"^([-\d\s.]+),\s*([-\d\s.]+)\(\s*([^)]*)\)\s*:\s*(\d+)$")


def parse_fis(text: str, source: str = "<fis>") -> AnfisModel:
    """Parse MATLAB ``.fis`` text (Sugeno, prod AND, wtaver, one output).

    Supported: ``gbellmf``, ``gaussmf``, ``trimf`` input MFs; ``linear`` and ``constant``
    output MFs (any mapping of rules to output MFs); rule weights; don't-care (0)
    antecedents. Refused with the line number: OR rules, negated antecedents, other MF
    types or methods.
    """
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
            hint = ("; it looks like a TS-LA JSON model: give it the .json suffix"
                    if line.startswith("{") else "")
            raise ModelFormatError(f"{source}: line {ln}: {line!r} comes before any "
                                   f"[Section]{hint}")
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
            problem = mf_problem(t, vals)
            if problem:
                raise fail(ln, f"input {i} MF{k}: {problem}")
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
    ante: list[list[int]] = []
    cons: list[list[float]] = []
    weights: list[float] = []
    for ln, line in sections["Rules"]:
        mm = _RULE.match(line)
        if not mm:
            raise fail(ln, f"rule must look like '1 2, 3 (1) : 1', got {line!r}")
        try:
            idx = [int(float(v)) for v in mm.group(1).split()]
            outs = [int(float(v)) for v in mm.group(2).split()]
            weight = float(mm.group(3))
        except (ValueError, OverflowError):  # OverflowError: an index of 1e400
            raise fail(ln, f"rule {line[:60]!r} has a field that is not a number in "
                       "range") from None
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
        problem = weight_problem(weight) if math.isfinite(weight) else (
            f"rule weight {weight!r} is not finite; use a weight in [0, 1]")
        if problem:
            raise fail(ln, f"rule {len(ante) + 1}: {problem}")
        ante.append(idx)
        cons.append(out_mfs[outs[0] - 1])
        weights.append(weight)
    if len(ante) != n_rules:
        raise fail(system["NumRules"][0], f"NumRules={n_rules} but [Rules] has {len(ante)} "
                   "rules (the file may be truncated)")
    problem = all_zero_problem(weights)
    if problem:
        raise fail("[Rules]", problem)
    try:
        model = AnfisModel(names, np.array(ranges), types, params, np.array(ante),
                           np.array(cons), order=1 if any_linear else 0,
                           rule_weights=np.array(weights), output_name=out_name,
                           output_range=np.array(out_range), name=name, mf_names=mf_names)
    except AnfisError as exc:
        raise ModelFormatError(f"{source}: {exc}") from None
    problem = probe_problem(model)
    if problem:
        raise ModelFormatError(f"{source}: {problem}")
    return model
