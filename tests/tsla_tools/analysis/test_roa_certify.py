"""The sampled certificate: the Hoeffding bound against hand-computed values, the sampler's
bounds and reproducibility, tiny certificates in a region the LQR surely recovers and one
it surely loses, the record's round trip and the command."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tsla_tools.analysis.roa import certify_report
from tsla_tools.analysis.roa.certify import Certificate, Region, certify, hoeffding_lower
from tsla_tools.analysis.roa.core import Criterion, RoaPlant
from tsla_tools.analysis.strict_json import dumps
from tsla_tools.cli.main import main

SHORT = Criterion(duration=3.0)


def test_hoeffding_bound_matches_hand_computed_values() -> None:
    """sqrt(ln(100) / 2000) = sqrt(4.6051702 / 2000) = 0.0479853;
    sqrt(ln(100) / 40) = 0.3393070."""
    assert hoeffding_lower(1.0, 1000, 0.01) == pytest.approx(1.0 - 0.0479853, abs=1e-7)
    assert hoeffding_lower(0.9, 20, 0.01) == pytest.approx(0.9 - 0.3393070, abs=1e-7)
    assert hoeffding_lower(0.1, 20, 0.01) == 0.0  # clipped: nothing is certified
    with pytest.raises(ValueError, match=r"p_hat=1\.1"):
        hoeffding_lower(1.1, 10)
    with pytest.raises(ValueError, match="n=0"):
        hoeffding_lower(0.5, 0)
    with pytest.raises(ValueError, match=r"delta=1\.0"):
        hoeffding_lower(0.5, 10, 1.0)


def test_the_sampler_stays_in_the_region_covers_it_and_repeats_with_its_seed() -> None:
    region = Region(math.radians(10.0), 0.5)
    s = region.sample(4000, seed=7)
    assert s.shape == (4000, 2)
    assert np.all(np.abs(s[:, 0]) <= region.phi_max) and np.all(np.abs(s[:, 1]) <= 0.5)
    # uniform: each half of each axis holds about half the samples, the edges are reached
    assert abs(np.mean(s[:, 0] > 0) - 0.5) < 0.03 and abs(np.mean(s[:, 1] > 0) - 0.5) < 0.03
    assert np.max(np.abs(s[:, 0])) > 0.99 * region.phi_max
    np.testing.assert_array_equal(s, region.sample(4000, seed=7))
    assert not np.array_equal(s, region.sample(4000, seed=8))
    assert np.all(Region(0.2, 0.0).sample(10, 1)[:, 1] == 0.0)
    with pytest.raises(ValueError, match="phi_max"):
        Region(0.0, 1.0)
    with pytest.raises(ValueError, match="phidot_max"):
        Region(0.1, -1.0)


def test_a_region_the_lqr_surely_recovers_is_certified_and_one_it_loses_is_not() -> None:
    """At ±5 V the LQR recovers every start within 5 deg and 0.2 rad/s (its largest phi0
    from rest is 18.5 deg) and none beyond 40 deg (the track trips first)."""
    plant = RoaPlant(v_max=5.0)
    lines: list[str] = []
    good = certify("lqr", Region(math.radians(5.0), 0.2), 20, 3, plant=plant,
                   criterion=SHORT, progress=lines.append)
    assert good.n == 20 and good.fraction == 1.0
    assert good.lower_bound == pytest.approx(1.0 - math.sqrt(math.log(100.0) / 40.0))
    assert lines and lines[-1].startswith("lqr: 20/20 trials, 20 recovered")
    lost = Region(math.radians(60.0), 0.0)
    bad = certify("lqr", lost, 20, 3, plant=plant, criterion=SHORT)
    far = [s for s in bad.samples if abs(s[0]) > math.radians(40.0)]
    assert far and not any(ok for *_, ok in far)
    assert bad.fraction < 1.0


def test_the_certificate_round_trips_through_its_files(tmp_path: Path) -> None:
    cert = certify("lqr", Region(math.radians(30.0), 1.0), 6, 1, plant=RoaPlant(),
                   criterion=Criterion(duration=1.0))
    again = Certificate.from_dict(json.loads(dumps(cert.to_dict())))
    assert again == cert
    paths = certify_report.write(cert, tmp_path)
    assert {p.name for p in paths} == {"certificate.json", "certificate.md",
                                       "certificate.png"}
    assert certify_report.read(tmp_path) == cert
    assert "| LQR | 6 |" in (tmp_path / "certificate.md").read_text()


def test_the_certify_command_writes_its_files_and_refuses_bad_values(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["roa", "certify", "--controller", "lqr", "--phi-max", "3", "--n", "4",
                 "--duration", "1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr()
    assert "| LQR | 4 | 4 |" in out.out and "lqr: 4/4 trials" in out.err
    assert certify_report.read(tmp_path).fraction == 1.0
    assert main(["roa", "certify", "--controller", "lqrr", "--phi-max", "3", "--out",
                 str(tmp_path / "x")]) == 2
    assert "did you mean 'lqr'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["roa", "certify", "--controller", "lqr", "--phi-max", "-3", "--out",
              str(tmp_path / "x")])
    assert exc.value.code == 2 and "'-3'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(("change", "where"), [
    (lambda d: d.update(seed="zero"), "seed: expected an integer"),
    (lambda d: d["plant"].update(v_max=[5]), "plant.v_max: expected a number"),
    (lambda d: d["samples"]["recovered"].append(True), "samples: expected three lists"),
    (lambda d: d.update(extra=1), "unknown keys ['extra']"),
    (lambda d: d.update(schema="tsla.roa/1"), "is this a tsla roa certify record"),
])
def test_a_malformed_certificate_file_is_refused_naming_the_file_and_the_key(
        tmp_path: Path, change: Callable[[dict[str, Any]], None], where: str) -> None:
    from tsla_tools.errors import RecordError

    cert = certify("lqr", Region(math.radians(10.0), 0.0), 2, 1, plant=RoaPlant(),
                   criterion=Criterion(duration=0.5))
    data = json.loads(dumps(cert.to_dict()))
    change(data)
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps(data))
    with pytest.raises(RecordError, match=re.escape(where)) as info:
        certify_report.read(path)
    assert str(path) in str(info.value)
