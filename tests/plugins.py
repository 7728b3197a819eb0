"""Controller plugins for tests: scaffolded as a user would, made visible without installing.

:func:`scaffold` runs ``tsla new controller NAME --dir DIR`` and writes the package's
distribution metadata in place (``setup.py egg_info``, as ``make setup`` does for the
project's own packages), so that a process with the package folder on its path finds the
entry point ``NAME = tsla_NAME.law:RECORD`` of the group ``tsla.controllers``, as after
``pip install -e``. :func:`plugin_env` is the environment of such a process;
:func:`visible` makes the plugin visible to this one (and forgets it after).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path


def scaffold(root: Path, name: str = "mine") -> Path:
    """The package folder of a freshly scaffolded controller ``name`` under ``root``."""
    tsla = str(Path(sys.executable).with_name("tsla"))
    out = subprocess.run([tsla, "new", "controller", name, "--dir", str(root)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    pkg = root / f"tsla_{name}"
    meta = subprocess.run([sys.executable, "setup.py", "-q", "egg_info"], cwd=pkg,
                          capture_output=True, text=True, timeout=60)
    assert meta.returncode == 0, meta.stdout + meta.stderr
    return pkg


def plugin_env(*packages: Path, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """``base`` (default: this environment) with the package folders first on PYTHONPATH."""
    env = dict(os.environ if base is None else base)
    paths = [str(p) for p in packages]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    return env


@contextmanager
def visible(*packages: Path) -> Iterator[None]:
    """The packages' controllers are in this process's registry while the block runs."""
    from tsla_controllers import registry

    added = [str(p) for p in packages if str(p) not in sys.path]
    sys.path[:0] = added
    registry.refresh()
    try:
        yield
    finally:
        for p in added:
            sys.path.remove(p)
        for mod in [m for m in sys.modules
                    if any(m.split(".")[0] == pkg.name for pkg in packages)]:
            del sys.modules[mod]
        registry.refresh()
