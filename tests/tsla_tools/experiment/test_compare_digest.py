"""The baseline comparison script, run as a user runs it: renaming, exact values, digest."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).with_name("compare_digest.py")


def doc(controller: str, peak: float, dup: float = 0.0) -> dict[str, object]:
    return {"runs": [{"test": "impulse_10", "controller": controller,
                      "metrics": {"peak_phi_deg": peak, "ss_error_x_m": "inf",
                                  "duplicates": dup}}]}


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True,
                          text=True, timeout=60)


def test_identical_under_renaming_exact_values_and_digest(tmp_path: Path) -> None:
    new, old, dig = tmp_path / "new.json", tmp_path / "old.json", tmp_path / "digest.json"
    old.write_text(json.dumps(doc("tsla", 0.1 + 0.2)))
    # the experiment's digest of the baseline: [test, controller, metrics without
    # duplicates, inf decoded as the experiment held it]
    dig.write_text(json.dumps([["impulse_10", "tsla", json.dumps(
        {"peak_phi_deg": 0.1 + 0.2, "ss_error_x_m": float("inf")}, sort_keys=True)]]))
    new.write_text(json.dumps(doc("anfis", 0.1 + 0.2, dup=3.0)))
    ok = run(str(new), "--baseline", str(old), "--digest", str(dig))
    assert ok.returncode == 0 and "IDENTICAL: 1 runs" in ok.stdout, ok.stdout + ok.stderr
    new.write_text(json.dumps(doc("anfis", 0.3)))  # 0.3 != 0.1 + 0.2 in floating point
    bad = run(str(new), "--baseline", str(old))
    assert bad.returncode == 1 and "impulse_10/anfis peak_phi_deg" in bad.stdout
    dig.write_text("[]")
    assert run(str(new), "--baseline", str(new), "--digest", str(dig)).returncode == 1


def test_keys_added_since_the_baseline_are_listed_not_compared(tmp_path: Path) -> None:
    new, old = tmp_path / "new.json", tmp_path / "old.json"
    old.write_text(json.dumps(doc("tsla", 1.5)))
    d = doc("anfis", 1.5)
    d["runs"][0]["metrics"]["state_source"] = "joint_states"  # type: ignore[index]
    new.write_text(json.dumps(d))
    ok = run(str(new), "--baseline", str(old))
    assert ok.returncode == 0 and "IDENTICAL: 1 runs, 2 metric values" in ok.stdout, ok.stdout
    assert 'added since the baseline (not compared): state_source = "joint_states"' in ok.stdout
    # once the baseline has the key, it is compared like any other
    old.write_text(json.dumps(d))
    d["runs"][0]["metrics"]["state_source"] = "true_state"  # type: ignore[index]
    new.write_text(json.dumps(d))
    bad = run(str(new), "--baseline", str(old))
    assert bad.returncode == 1 and "state_source" in bad.stdout
