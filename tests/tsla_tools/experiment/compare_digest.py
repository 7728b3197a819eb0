"""Compare the measured runs of two metrics.json files, bit for bit (a baseline check).

    .venv/bin/python tests/tsla_tools/experiment/compare_digest.py NEW.json \\
        [--baseline /tmp/baseline_metrics.json] [--rename tsla=anfis] \\
        [--digest /tmp/baseline_digest.json]

Reads both files as plain JSON (the baseline may predate the typed records: schema
``tsla-metrics/1``), renames controllers of the baseline (``tsla`` is ``anfis`` now), and
compares every run's metrics value by value, exactly (the JSON text of each value), except
``duplicates`` (start-up re-sends of sample 0, a fact about the recording that the
experiment's own digest leaves out too). Keys the run record gained after the baseline
(:data:`ADDED`: ``state_source``, the topic the state came from) are not compared when
the baseline run lacks them; their values in the new file are listed instead. With
``--digest`` it also checks that the baseline file is the one that digest was taken from.
Exit code 0 if every run matches, 1 otherwise (each difference printed).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

IGNORED = ("duplicates",)
ADDED = ("state_source",)
"""Keys added to a run's metrics since the baseline (compared only if the baseline has them)."""
INFINITIES = {"inf": float("inf"), "-inf": float("-inf")}


def _decode(v: object) -> object:
    """A metric value as the experiment held it: ``"inf"`` strings back to floats."""
    return INFINITIES.get(v, v) if isinstance(v, str) else v


def runs_of(doc: object, rename: dict[str, str]) -> dict[tuple[str, str], dict[str, object]]:
    assert isinstance(doc, dict) and isinstance(doc.get("runs"), list), "not a metrics.json"
    out: dict[tuple[str, str], dict[str, object]] = {}
    for r in doc["runs"]:
        key = (str(r["test"]), rename.get(str(r["controller"]), str(r["controller"])))
        metrics = r["metrics"] or {}
        out[key] = {k: _decode(v) for k, v in metrics.items() if k not in IGNORED}
    return out


def digest(doc: object, rename: dict[str, str]) -> str:
    """The experiment's digest of a file (sorted ``[test, controller, metrics JSON]``)."""
    rows = sorted((t, c, json.dumps(m, sort_keys=True)) for (t, c), m in
                  runs_of(doc, rename).items())
    return json.dumps(rows)


def added(new: object, base: object, rename: dict[str, str]) -> dict[str, set[str]]:
    """Values of the :data:`ADDED` keys in the new runs whose baseline run lacks them."""
    a, b = runs_of(new, {}), runs_of(base, rename)
    out: dict[str, set[str]] = {}
    for key in sorted(set(a) & set(b)):
        for name in ADDED:
            if name in a[key] and name not in b[key]:
                out.setdefault(name, set()).add(json.dumps(a[key][name]))
    return out


def compare(new: object, base: object, rename: dict[str, str]) -> list[str]:
    """Every difference between the runs of ``new`` and ``base`` (empty: identical)."""
    a, b = runs_of(new, {}), runs_of(base, rename)
    problems = [f"run {k} only in the new file" for k in sorted(set(a) - set(b))]
    problems += [f"run {k} missing from the new file" for k in sorted(set(b) - set(a))]
    for key in sorted(set(a) & set(b)):
        ma, mb = a[key], b[key]
        for name in sorted(set(ma) | set(mb)):
            if name in ADDED and name not in mb:
                continue  # listed by added(), not a difference
            va, vb = json.dumps(ma.get(name)), json.dumps(mb.get(name))
            if va != vb:
                problems.append(f"{key[0]}/{key[1]} {name}: new {va} != baseline {vb}")
    return problems


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("new", type=Path, help="metrics.json of the new run")
    p.add_argument("--baseline", type=Path, default=Path("/tmp/baseline_metrics.json"))
    p.add_argument("--rename", action="append", default=["tsla=anfis"],
                   metavar="OLD=NEW", help="controller renamed since the baseline")
    p.add_argument("--digest", type=Path, default=None,
                   help="the baseline's digest file, to check the baseline itself")
    args = p.parse_args(argv)
    rename = dict(item.split("=", 1) for item in args.rename)
    new = json.loads(args.new.read_text(encoding="utf-8"))
    base = json.loads(args.baseline.read_text(encoding="utf-8"))
    problems = compare(new, base, rename)
    if args.digest is not None:
        if digest(base, {}) != args.digest.read_text(encoding="utf-8").strip():
            problems.append(f"{args.baseline} does not match the digest {args.digest}")
    n = len(runs_of(new, {}))
    extra = added(new, base, rename)
    values = sum(len(m) for m in runs_of(new, {}).values()) - sum(
        1 for m in runs_of(new, {}).values() for k in extra if k in m)
    for name, vals in extra.items():
        print(f"added since the baseline (not compared): {name} = {', '.join(sorted(vals))}")
    if problems:
        print("\n".join(problems))
        print(f"DIFFERENT: {len(problems)} difference(s) over {n} runs")
        return 1
    print(f"IDENTICAL: {n} runs, {values} metric values bit for bit (renamed: "
          f"{', '.join(f'{k} -> {v}' for k, v in rename.items())}; ignored: "
          f"{', '.join(IGNORED)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
