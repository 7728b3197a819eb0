"""``scenarios/swingup.yaml``: the example plugin swings the pole up from hanging on the ip02
hardware profile, catches it and holds it within the track; the report and ``metrics.json``
give its time to upright and peak |x|, with an animation.

The run is a shortened copy of the scenario (the swing-up alone, 8 s, a small GIF). The
reference is the plugin's law on the plant's integrator (the offline core equals the
lockstep graph sample for sample), with the time to upright counted here from its angles.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from tsla_controllers import registry
from tsla_plant.config import PlantConfig
from tsla_plant.integrate import integrate
from tsla_tools.experiment.runner import run_experiment
from tsla_tools.experiment.scenario import load_scenario
from tsla_tools.report.metrics_file import read_metrics

SWINGUP = Path(__file__).resolve().parents[3] / "scenarios" / "swingup.yaml"
DURATION = 8.0
needs_plugin = pytest.mark.skipif(
    not registry.known("swingup"),
    reason="the swingup example plugin is not registered: make setup builds examples/")


def _short(folder: Path) -> Path:
    data = yaml.safe_load(SWINGUP.read_text())
    data["controllers"] = ["swingup"]
    data["tests"]["response"]["duration"] = DURATION
    data["animations"] = {"controller": "swingup", "before": 0.0, "seconds": 2.0, "fps": 4,
                          "width": 160, "height": 120}
    path = folder / "swingup_short.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _reference(plant: dict[str, object], band_deg: float) -> tuple[float, float]:
    """(time to upright [s], peak |x| [m]) of the plugin's law on the offline core."""
    law = registry.get("swingup")
    values = law.spec().validate({})
    cfg = PlantConfig.from_flat(plant)  # type: ignore[arg-type]
    traj = integrate(DURATION, cfg.model, cfg.initial_state, law.factory(values), None,
                     cfg.actuator, cfg.rate_hz, cfg.substeps, delay_ticks=cfg.command_delay,
                     sensors=cfg.sensors, track_limit=cfg.track_limit)
    assert traj.tripped_at is None
    phi = traj.deviation[:, 2]
    t_up = math.inf
    for k in range(len(phi) - 1, -1, -1):  # walk back from the end while upright
        if abs(phi[k]) >= math.radians(band_deg):
            break
        t_up = traj.t[k]
    return float(t_up), float(np.max(np.abs(traj.deviation[:, 0])))


def test_the_swingup_scenario_is_valid_and_starts_hanging_on_ip02() -> None:
    s = load_scenario(SWINGUP)
    assert s.plant["hardware.profile"] == "ip02" and s.plant["initial_state"] == [0.0] * 4
    assert s.tests_response is not None and not s.trains and not s.stage1
    assert [p.name for p in s.test_runs()] == ["response"]


@pytest.mark.ros
@pytest.mark.slow
@needs_plugin
def test_it_swings_up_and_holds_within_the_track_and_the_report_says_when(
        tmp_path: Path) -> None:
    out = tmp_path / "out"
    lines: list[str] = []
    result = run_experiment(_short(tmp_path), out, progress=lines.append)
    scenario = result.scenario
    assert scenario is not None and scenario.tests_response is not None
    band, track = scenario.tests_response.upright_band_deg, scenario.plant["track_limit"]
    (run,) = result.runs
    assert (run.test, run.controller) == ("response", "swingup") and run.metrics is not None
    m = run.metrics
    t_up, peak_x = _reference(dict(scenario.plant), band)
    # swung up, caught and held: upright from t_up to the end, at least 3 s of it
    assert m.time_to_upright_s is not None and m.time_to_upright_s < DURATION - 3.0
    assert m.time_to_upright_s == pytest.approx(t_up, abs=1e-9)
    # within the track: no safety stop, |x| well inside the limit
    assert m.tripped_at_s is None and m.response.verdict != "tripped"
    assert isinstance(track, float) and m.response.peak_x_m < track - 0.1
    assert m.response.peak_x_m == pytest.approx(peak_x, rel=1e-9)
    assert m.state_source == "true_state"  # ip02: joint_states is a measurement
    # metrics.json carries it (read back through the record), the report prints it
    back = read_metrics(out / "metrics.json")
    assert back == result
    assert back.summary.value("response", "swingup", "time_to_upright_s") == m.time_to_upright_s
    text = (out / "report.md").read_text(encoding="utf-8")
    assert "## Response test (no disturbance)" in text
    assert f"| time to upright [s] | {m.time_to_upright_s:.4g} |" in text
    assert "`time_to_upright_s`" in text and "Swing-up is upright from t =" in text
    for paper_only in ("## Impulse test", "## White-noise test", "## ANFIS training",
                       "## The paper's relative claims", "## Errata"):
        assert paper_only not in text, paper_only  # none of the paper's tests was run
    (gif,) = result.animations
    assert gif.label == "swingup, ip02" and (out / gif.path).stat().st_size > 0
    assert gif.path in text
    assert (out / "figures" / "response_overlay.png").is_file()
