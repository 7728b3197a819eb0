"""A broken controller plugin is skipped with one warning line naming its distribution and
its entry point; discovery goes on with every other record (the built-ins, good plugins).

Broken: a module that fails to import (raises, exits, is missing), an entry point that does
not load to a ControllerRecord, a record whose name is not its entry point's or not a
controller name, a parameter default its own spec refuses, a second entry point for a name
already taken. The plugins are distributions written in a temporary folder
(:mod:`fake_dists`), found through the folder on ``sys.path`` or ``PYTHONPATH``.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import uuid
from pathlib import Path

import pytest
from fake_dists import GOOD, on_path, write_dist

from tsla_controllers import registry

BUILT_INS = ("pi", "pid", "lqr", "anfis", "mpc")

RECORD_OF = """
from tsla_controllers.lqr import LqrController
from tsla_controllers.registry import ControllerRecord

RECORD = ControllerRecord(name={name!r}, display="X", description="x", params=(),
                          factory={factory})
"""

BROKEN: dict[str, tuple[str, str, str]] = {
    # kind: (module source, attribute, what the line says)
    "import_raises": ('raise RuntimeError("no such device")\n', "RECORD",
                      "failed to import: RuntimeError: no such device"),
    "import_exits": ("raise SystemExit(3)\n", "RECORD", "failed to import: SystemExit: 3"),
    "import_missing_dependency": ("import tsla_no_such_dependency\n", "RECORD",
                                  "failed to import: ModuleNotFoundError"),
    "attribute_missing": ("OTHER = 1\n", "RECORD", "failed to import: AttributeError"),
    "not_a_record": ('RECORD = {"name": "broken"}\n', "RECORD",
                     "loads a dict, not a tsla_controllers.registry.ControllerRecord"),
    "a_class_not_a_record": ("class RECORD:\n    pass\n", "RECORD",
                             "loads a type, not a tsla_controllers.registry.ControllerRecord"),
    "invalid_default": (
        "from tsla_msgs_py.paramspec import Param, ParamType, Range\n"
        "GAIN = Param('gain', ParamType.DOUBLE, -1.0, 'a gain', '1', range=Range(0.0, None))\n",
        "GAIN", "invalid parameter default: "),
    "record_named_otherwise": (RECORD_OF.format(name="other", factory="lambda v: None"),
                               "RECORD", "its record is named 'other': name the entry point "
                               "other"),
    "record_name_not_a_name": (RECORD_OF.format(name="Broken-Law", factory="lambda v: None"),
                               "RECORD", "name 'Broken-Law' is not a controller name"),
    "record_named_none": (RECORD_OF.format(name="none", factory="lambda v: None"), "RECORD",
                          "name 'none' is the mux's 'no controller'"),
    "factory_not_callable": (RECORD_OF.format(name="broken", factory="42"), "RECORD",
                             "factory is not callable"),
}
"""Each kind of broken plugin (entry point ``broken``, ``other`` for the misnamed one)."""


def _dist(kind: str) -> str:
    return f"fake_{kind}_{uuid.uuid4().hex[:8]}"  # warned once per process: one name per test


def _lines(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [r.getMessage() for r in caplog.records
            if r.name == registry.__name__ and r.levelno == logging.WARNING]


@pytest.fixture
def plugins(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> Path:
    """A folder of distributions with one good plugin (``good``) in it."""
    caplog.set_level(logging.WARNING, logger=registry.__name__)
    return write_dist(tmp_path, _dist("good"), {"good": "fake_good:RECORD"},
                      {"fake_good": GOOD.format(name="good")})


@pytest.mark.parametrize("kind", list(BROKEN))
def test_a_broken_plugin_is_skipped_with_one_line_naming_it_and_the_rest_load(
        plugins: Path, caplog: pytest.LogCaptureFixture, kind: str) -> None:
    source, attr, says = BROKEN[kind]
    dist, module = _dist(kind), f"fake_mod_{kind}"
    entry = "broken"
    write_dist(plugins, dist, {entry: f"{module}:{attr}"}, {module: source})
    with on_path(plugins):
        names = registry.names()
        problems = registry.problems()
        assert registry.get("good").name == "good"
    assert names[:len(BUILT_INS)] == BUILT_INS and "good" in names, names
    assert "broken" not in names and "other" not in names
    lines = _lines(caplog)
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("controller plugin skipped: "), line
    assert f"entry point {entry} = {module}:{attr} of {dist} (group tsla.controllers)" in line
    assert says in line, line
    assert "\n" not in line
    assert [p.entry_point for p in problems] == [
        f"entry point {entry} = {module}:{attr} of {dist} (group tsla.controllers)"]


def test_a_second_entry_point_for_a_name_is_skipped_naming_the_one_kept(
        plugins: Path, caplog: pytest.LogCaptureFixture) -> None:
    first, second = _dist("twin_a"), _dist("twin_b")
    write_dist(plugins, first, {"twin": "fake_twin_a:RECORD"},
               {"fake_twin_a": GOOD.format(name="twin")})
    write_dist(plugins, second, {"twin": "fake_twin_b:RECORD"},
               {"fake_twin_b": GOOD.format(name="twin")})
    with on_path(plugins):
        kept = registry.source("twin")
        assert registry.get("twin").name == "twin" and "good" in registry.names()
    assert kept == f"entry point twin = fake_twin_a:RECORD of {first} (group tsla.controllers)"
    lines = _lines(caplog)
    assert len(lines) == 1, lines
    assert f"entry point twin = fake_twin_b:RECORD of {second}" in lines[0], lines
    assert f"duplicate controller name 'twin' (kept {kept})" in lines[0], lines


def test_a_plugin_cannot_take_a_built_in_name(plugins: Path,
                                              caplog: pytest.LogCaptureFixture) -> None:
    dist = _dist("impostor")
    write_dist(plugins, dist, {"lqr": "fake_impostor:RECORD"},
               {"fake_impostor": GOOD.format(name="lqr")})
    with on_path(plugins):
        kept = registry.source("lqr")
        record = registry.get("lqr")
    assert "tsla_controllers" in kept and dist not in kept, kept
    assert record.display == "LQR"  # the built-in's record, not the plugin's
    lines = _lines(caplog)
    assert len(lines) == 1 and dist in lines[0] and "duplicate controller name 'lqr'" in \
        lines[0], lines


def test_a_broken_plugin_is_warned_once_per_process(plugins: Path,
                                                    caplog: pytest.LogCaptureFixture) -> None:
    write_dist(plugins, _dist("twice"), {"broken": "fake_twice:RECORD"},
               {"fake_twice": "raise ImportError('no')\n"})
    with on_path(plugins):
        registry.names()
        registry.refresh()  # a second discovery (a test, a new build)
        registry.names()
        assert len(registry.problems()) == 1  # still skipped, not warned again
    assert len(_lines(caplog)) == 1, _lines(caplog)


def test_discovery_in_a_fresh_process_prints_one_line_per_broken_plugin_and_goes_on(
        tmp_path: Path) -> None:
    dists = {}
    for kind in ("import_raises", "not_a_record", "invalid_default"):
        source, attr, _ = BROKEN[kind]
        dists[kind] = _dist(kind)
        write_dist(tmp_path, dists[kind], {f"bad_{kind}": f"fake_mod_{kind}:{attr}"},
                   {f"fake_mod_{kind}": source})
    write_dist(tmp_path, _dist("good"), {"good": "fake_good:RECORD"},
               {"fake_good": GOOD.format(name="good")})
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(tmp_path), env.get("PYTHONPATH"))
                                        if p)
    out = subprocess.run([sys.executable, "-c", "from tsla_controllers import registry; "
                          "print(','.join(registry.names()))"], env=env, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    names = out.stdout.strip().split(",")
    assert tuple(names[:len(BUILT_INS)]) == BUILT_INS and "good" in names, out.stdout
    assert not [n for n in names if n.startswith("bad_")], out.stdout
    lines = out.stderr.splitlines()
    assert len(lines) == len(dists), out.stderr
    for kind, dist in dists.items():
        said = [ln for ln in lines if f"entry point bad_{kind} = fake_mod_{kind}:" in ln]
        assert len(said) == 1 and dist in said[0] and BROKEN[kind][2] in said[0], lines
