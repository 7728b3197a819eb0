"""``tsla`` starts light: ``--help`` and every command module's ``register`` import nothing heavy.

Each check runs in a fresh interpreter (``sys.modules`` of this test process is full of
everything) and lists the heavy packages it finds loaded. Speed is a benchmark figure
(``benchmarks/bench_anfis.py`` times ``tsla --help``); these tests only check the rule.
"""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys

import pytest

from tsla_tools.cli.main import COMMAND_MODULES, COMMANDS, build_parser

HEAVY = ("numpy", "scipy", "control", "matplotlib", "rclpy", "mcap", "yaml")
"""Packages a command may import only inside its handler."""

_PROBE = """
import json, sys
HEAVY = {heavy!r}
{body}
print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set(HEAVY))))
"""


def heavy_imports(body: str) -> list[str]:
    """The heavy packages loaded after running ``body`` in a fresh interpreter."""
    code = _PROBE.format(heavy=HEAVY, body=body)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert isinstance(loaded, list)
    return loaded


def test_help_imports_nothing_heavy() -> None:
    body = ("from tsla_tools.cli.main import build_parser\n"
            "build_parser(['--help']).format_help()\n"
            "import contextlib, importlib, io\n"
            "m = importlib.import_module('tsla_tools.cli.main')\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        m.main(['--help'])\n    except SystemExit:\n        pass\n")
    assert heavy_imports(body) == []


@pytest.mark.parametrize("module", COMMAND_MODULES)
def test_registering_a_command_module_imports_nothing_heavy(module: str) -> None:
    body = ("import argparse, importlib\n"
            f"mod = importlib.import_module({module!r})\n"
            "mod.register(argparse.ArgumentParser().add_subparsers())\n")
    assert heavy_imports(body) == []


def test_command_table_help_equals_each_modules_own_help() -> None:
    registered: dict[str, tuple[str, str | None]] = {}
    for module in COMMAND_MODULES:
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module).register(sub)
        for action in sub._choices_actions:  # the (name, help) of each add_parser
            registered[action.dest] = (module, action.help)
    assert set(registered) == set(COMMANDS)
    for command, (module, text) in COMMANDS.items():
        assert registered[command] == (module, text), command


def test_the_lazy_parser_has_every_command_and_the_selected_ones_arguments() -> None:
    full = build_parser(None)
    lazy = build_parser(["train", "--help"])
    sub_full = next(a for a in full._actions if isinstance(a, argparse._SubParsersAction))
    sub_lazy = next(a for a in lazy._actions if isinstance(a, argparse._SubParsersAction))
    assert list(sub_full.choices) == list(sub_lazy.choices)
    assert sub_lazy.choices["train"].format_help() == sub_full.choices["train"].format_help()
