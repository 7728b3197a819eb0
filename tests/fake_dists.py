"""Controller plugins for tests, as installed distributions without installing anything.

:func:`write_dist` writes, under a folder, what ``pip install`` leaves in site-packages:
``<dist>-0.1.dist-info/METADATA`` and ``entry_points.txt`` (the group ``tsla.controllers``)
and the plugin's modules. With the folder on ``sys.path`` (:func:`on_path`) or
``PYTHONPATH`` (``plugins.plugin_env``) the registry finds the entry points like any
installed plugin's. :data:`MODULES` are ready-made plugins: broken ones of each kind and
laws that raise, return NaN or take 100 ms a call.
"""

from __future__ import annotations

import sys
import textwrap
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

GOOD = """
from tsla_controllers.lqr import LqrController
from tsla_controllers.registry import ControllerRecord

RECORD = ControllerRecord(name="{name}", display="{name}", description="an LQR",
                          params=(), factory=lambda values: LqrController())
"""
"""A valid record: the built-in LQR under the name ``{name}``."""

LAWS = """
import math
import time

from tsla_controllers.lqr import LqrController
from tsla_controllers.registry import ControllerRecord


class Raises(LqrController):
    def compute(self, t, state):
        raise RuntimeError("this law is broken")


class ReturnsNan(LqrController):
    def compute(self, t, state):
        return math.nan


class Slow(LqrController):
    def compute(self, t, state):
        time.sleep(0.1)  # 100 ms a call: 20 sample periods at 200 Hz
        return super().compute(t, state)


def _record(name, law):
    return ControllerRecord(name=name, display=name.upper(), description=law.__name__,
                            params=(), factory=lambda values: law())


RAISES = _record("raises", Raises)
NAN = _record("nan_law", ReturnsNan)
SLOW = _record("slow", Slow)
"""
"""Laws that run but fail: entry points ``raises``, ``nan_law`` and ``slow``."""

LAW_ENTRIES = {"raises": "fake_laws:RAISES", "nan_law": "fake_laws:NAN", "slow": "fake_laws:SLOW"}
"""The entry points of :data:`LAWS` (module ``fake_laws``)."""


def write_dist(root: Path, dist: str, entries: Mapping[str, str],
               modules: Mapping[str, str]) -> Path:
    """Write the distribution ``dist`` (its entry points ``name -> module:attr`` in the
    group ``tsla.controllers``, its modules ``module name -> source``) under ``root``."""
    info = root / f"{dist}-0.1.dist-info"
    info.mkdir(parents=True, exist_ok=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    lines = "".join(f"{name} = {target}\n" for name, target in entries.items())
    (info / "entry_points.txt").write_text(f"[tsla.controllers]\n{lines}")
    for module, source in modules.items():
        path = root / (module.replace(".", "/") + ".py")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(source).lstrip())
    return root


@contextmanager
def on_path(root: Path) -> Iterator[None]:
    """The distributions under ``root`` are in this process's registry while the block
    runs (their modules are forgotten after)."""
    from tsla_controllers import registry

    before = set(sys.modules)
    sys.path.insert(0, str(root))
    registry.refresh()
    try:
        yield
    finally:
        sys.path.remove(str(root))
        for mod in set(sys.modules) - before:
            module = sys.modules.get(mod)
            if str(root) in str(getattr(module, "__file__", "") or ""):
                del sys.modules[mod]
        registry.refresh()
