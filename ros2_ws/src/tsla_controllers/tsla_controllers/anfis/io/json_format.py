"""The project's ANFIS model file: versioned JSON (``"format": "tsla-anfis"``, ``"version": 1``)::

    {"format": "tsla-anfis", "version": 1, "name": "anfis", "type": "sugeno", "order": 1,
     "and_method": "prod", "defuzz_method": "wtaver",
     "inputs": [{"name": "x", "range": [lo, hi],
                 "mfs": [{"name": "in1mf1", "type": "gbellmf", "params": [a, b, c]}, ...]},
                ...],
     "output": {"name": "force", "range": [lo, hi]},
     "rules": [{"if": [1, 1, 2, 1], "then": [p_1, ..., p_n, r], "weight": 1.0}, ...],
     "metadata": {...the training record, tsla_tools.training.records...}}

``"if"`` holds 1-based MF indices per input (0 = don't care); ``"then"`` the linear
consequent ``f = p . x + r``. Floats are written with ``repr`` precision, so a round trip
reproduces outputs exactly. Reading is validated (no pickle, no eval): a malformed,
truncated, mistyped, too deeply nested (> :data:`.files.MAX_JSON_DEPTH`) file is refused
with a :class:`ModelFormatError` naming the file and the place in it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from tsla_controllers.anfis.errors import AnfisError, ModelFormatError
from tsla_controllers.anfis.io.checks import (
    all_zero_problem,
    mf_problem,
    probe_problem,
    weight_problem,
)
from tsla_controllers.anfis.io.files import MAX_JSON_DEPTH, json_depth_error
from tsla_controllers.anfis.membership import MF_TYPES, N_PARAMS
from tsla_controllers.anfis.model import AnfisModel

FORMAT_NAME = "tsla-anfis"
FORMAT_VERSION = 1


def model_to_dict(model: AnfisModel, metadata: Mapping[str, object] | None = None
                  ) -> dict[str, object]:
    """The JSON-ready dictionary of ``model`` (see the module docstring)."""
    n = model.n_inputs
    assert model.mf_names is not None and model.rule_weights is not None
    assert model.output_range is not None
    inputs: list[dict[str, object]] = []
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

    def get(self, obj: Mapping[str, object], key: str, where: str) -> object:
        if key not in obj:
            raise self.fail(where, f"missing key {key!r}")
        return obj[key]

    def obj(self, v: object, where: str) -> Mapping[str, object]:
        if not isinstance(v, dict):
            raise self.fail(where, f"expected an object, got {_tname(v)}")
        return v

    def lst(self, v: object, where: str, n: int | None = None, min_n: int = 0) -> list[object]:
        if not isinstance(v, list):
            raise self.fail(where, f"expected a list, got {_tname(v)}")
        if n is not None and len(v) != n:
            raise self.fail(where, f"expected {n} elements, got {len(v)}")
        if len(v) < min_n:
            raise self.fail(where, f"expected at least {min_n} elements, got {len(v)}")
        return v

    def num(self, v: object, where: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(where, f"expected a number, got {_tname(v)} {v!r}")
        try:
            value = float(v)
        except OverflowError:  # an integer past the float range (10**400)
            digits = len(str(v).lstrip("-"))
            raise self.fail(where, f"expected a number within ±1.8e308, got an integer of "
                            f"{digits} digits") from None
        if not math.isfinite(value):
            raise self.fail(where, f"expected a finite number, got {v!r}")
        return value

    def int_(self, v: object, where: str) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(where, f"expected an integer, got {_tname(v)} {v!r}")
        return int(v)

    def str_(self, v: object, where: str) -> str:
        if not isinstance(v, str):
            raise self.fail(where, f"expected a string, got {_tname(v)} {v!r}")
        return v

    def nums(self, v: object, where: str, n: int | None = None) -> list[float]:
        return [self.num(x, f"{where}[{k}]") for k, x in enumerate(self.lst(v, where, n))]


def _tname(v: object) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            int: "an integer", float: "a number", type(None): "null"}.get(type(v), type(v).__name__)


def model_from_dict(doc: object, source: str = "<model>"
                    ) -> tuple[AnfisModel, dict[str, object]]:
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
            row = v.nums(v.get(mf, "params", wk), f"{wk}.params", N_PARAMS[t])
            problem = mf_problem(t, row)
            if problem:
                raise v.fail(f"{wk}.params", problem)
            rows.append(row)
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
        weight = v.num(r.get("weight", 1.0), f"{w}.weight")
        problem = weight_problem(weight)
        if problem:
            raise v.fail(f"{w}.weight", problem)
        weights.append(weight)
    problem = all_zero_problem(weights)
    if problem:
        raise v.fail("rules[*].weight", problem)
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
    problem = probe_problem(model)
    if problem:
        raise ModelFormatError(f"{source}: {problem}")
    return model, meta


def model_to_json(model: AnfisModel, metadata: Mapping[str, object] | None = None) -> str:
    """The JSON text of ``model`` and its metadata (strict JSON, one trailing newline)."""
    try:
        text = json.dumps(model_to_dict(model, metadata), indent=1, allow_nan=False,
                          default=_json_default)
    except (TypeError, ValueError) as exc:
        raise AnfisError(f"model or metadata cannot be written as JSON: {exc}") from None
    return text + "\n"


def parse_json(text: str, source: str = "<model>",
               max_depth: int = MAX_JSON_DEPTH) -> tuple[AnfisModel, dict[str, object]]:
    """Parse and validate JSON model text; returns ``(model, metadata)``.

    The nesting depth is measured before parsing (without recursion), so a deeply nested
    document is refused with its position instead of overflowing the parser.
    """
    if not text.strip():
        raise ModelFormatError(f"{source}: the file is empty; retrain or restore the model")
    deep = json_depth_error(text, max_depth)
    if deep is not None:
        raise ModelFormatError(f"{source}: {deep}; a model file nests 6 levels, so this is "
                               "not a TS-LA model (or it is corrupted)")

    def no_constants(c: str) -> None:
        raise ValueError(f"non-finite number {c} is not allowed")

    def no_duplicates(pairs: list[tuple[str, object]]) -> dict[str, object]:
        seen: dict[str, object] = {}
        for key, value in pairs:
            if key in seen:
                raise ValueError(f"key {key!r} appears twice in one object (JSON keeps the "
                                 "last silently); keep one")
            seen[key] = value
        return seen

    try:
        doc = json.loads(text, parse_constant=no_constants, object_pairs_hook=no_duplicates)
    except json.JSONDecodeError as exc:
        hint = (" (the file looks truncated)" if exc.pos >= len(text.rstrip()) - 1 else
                "; it looks like a MATLAB .fis file: give it the .fis suffix"
                if text.lstrip().startswith("[System]") else "")
        raise ModelFormatError(f"{source}: invalid JSON at line {exc.lineno} column "
                               f"{exc.colno}: {exc.msg}{hint}") from None
    except ValueError as exc:
        raise ModelFormatError(f"{source}: {exc}") from None
    return model_from_dict(doc, source)
