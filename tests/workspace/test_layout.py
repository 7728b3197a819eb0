"""The workspace is a real ROS 2 workspace: colcon types, ament index, ros2-run layout."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
VENV = ROOT / ".venv"
PACKAGES = {"tsla_msgs_py": [], "tsla_plant": ["plant"],
            "tsla_controllers": ["lqr", "pi", "pid", "anfis", "mpc", "mux"],
            "tsla_tools": ["disturbance", "recorder", "replay", "view", "tsla"]}


def _sourced(cmd: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AMENT", "COLCON"))}
    script = f"source {ROOT}/ros2_ws/install/setup.bash && {cmd}"
    return subprocess.run(["bash", "-c", script], capture_output=True, text=True, env=env,
                          timeout=60, cwd=ROOT)


def test_colcon_sees_ament_python_packages() -> None:
    out = subprocess.run([str(VENV / "bin" / "colcon"), "list"], capture_output=True,
                         text=True, cwd=ROOT / "ros2_ws", check=True).stdout
    for pkg in PACKAGES:
        assert f"{pkg}\t" in out
        line = next(ln for ln in out.splitlines() if ln.startswith(pkg + "\t"))
        assert "(ros.ament_python)" in line, line


def test_ament_index_finds_packages_and_executables() -> None:
    names = json.dumps(list(PACKAGES))
    code = ("import json; from ament_index_python.packages import get_package_prefix; "
            f"print(json.dumps({{p: get_package_prefix(p) for p in {names}}}))")
    proc = _sourced(f"{VENV}/bin/python -c '{code}'")
    assert proc.returncode == 0, proc.stderr
    prefixes = json.loads(proc.stdout.strip().splitlines()[-1])
    for pkg, exes in PACKAGES.items():
        prefix = Path(prefixes[pkg])
        assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).exists()
        for exe in exes:
            path = prefix / "lib" / pkg / exe
            assert path.exists() and os.access(path, os.X_OK), path


@pytest.mark.ros
def test_installed_executable_runs_like_ros2_run() -> None:
    """What `ros2 run tsla_plant plant` would execute: it starts and validates parameters."""
    proc = _sourced(f"{ROOT}/ros2_ws/install/tsla_plant/lib/tsla_plant/plant "
                    "--ros-args -p mode:=warp")
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "mode='warp'" in proc.stderr


def test_tsla_runs_without_sourcing() -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AMENT", "COLCON"))}
    proc = subprocess.run([str(VENV / "bin" / "tsla"), "--help"], capture_output=True,
                          text=True, env=env, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "model" in proc.stdout


def test_numerics_import_no_ros() -> None:
    """Style rule 1: the numerics are plain modules."""
    code = ("import sys; import tsla_plant.dynamics, tsla_plant.linear, tsla_plant.integrate, "
            "tsla_plant.config, tsla_plant.disturbance, tsla_plant.sensors, tsla_plant.friction, "
            "tsla_plant.hardware, tsla_plant.loop, tsla_plant.batch, tsla_controllers.lqr, "
            "tsla_controllers.pid, tsla_controllers.registry, tsla_controllers.mux, "
            "tsla_controllers.batch, tsla_msgs_py.inputs, tsla_msgs_py.paramspec, "
            "tsla_tools.analysis.metrics, tsla_tools.sweep.runner; "
            "bad = [m for m in sys.modules if m.startswith(('rclpy', 'sensor_msgs'))]; "
            "print(bad); sys.exit(1 if bad else 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
