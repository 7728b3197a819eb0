"""A small MPC-teacher scenario for the tests (offline stage 1, a short horizon)."""

from __future__ import annotations

from pathlib import Path

import yaml

EPISODES = [
    *({"name": f"phi{s}{i}", "duration": 2.0, "initial": [0.0, 0.0, sgn * a, 0.0]}
      for i, a in enumerate((0.1, 0.2, 0.28)) for s, sgn in (("p", 1), ("n", -1))),
    *({"name": f"x{s}{i}", "duration": 2.0, "initial": [sgn * a, 0.0, 0.0, 0.0]}
      for i, a in enumerate((0.2, 0.4)) for s, sgn in (("p", 1), ("n", -1))),
    *({"name": f"knock{s}", "duration": 2.0, "initial": [0.0, 0.0, 0.0, 0.0],
       "impulse": {"target": "pole", "magnitude": sgn * 0.35, "width": 0.1, "times": [0.2]}}
      for s, sgn in (("p", 1), ("n", -1))),
    {"name": "mixed1", "duration": 2.0, "initial": [0.18, 0.3, 0.0, -0.43]},
    {"name": "mixed2", "duration": 2.0, "initial": [-0.27, -0.12, -0.04, -0.9]},
    {"name": "mixed3", "duration": 2.0, "initial": [-0.04, 0.47, 0.16, 0.69]},
    {"name": "held_mixed", "duration": 2.0, "initial": [0.1, -0.2, -0.12, 0.4]},
    {"name": "held_phi", "duration": 2.0, "initial": [0.0, 0.0, 0.24, 0.0]},
]

SCENARIO = {
    "name": "test_teacher",
    "plant": {"rate_hz": 200.0, "substeps": 5, "actuator.kind": "dc_motor", "track_limit": 0.5},
    "mpc": {"horizon": 40, "track_margin": 0.05},
    "teachers": [{"name": "v5", "v_max": 5.0, "heldout": ["held_mixed", "held_phi"],
                  "episodes": EPISODES}],
    "training": {"epochs": 15, "mfs": 2, "train": 2500, "check": 400, "seed": 0},
    "comparison": {"duration": 3.0, "bisection_steps": 3, "knock_max": 1.0},
}


def write_scenario(path: Path, **changes: object) -> Path:
    doc = {**SCENARIO, **changes}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path
