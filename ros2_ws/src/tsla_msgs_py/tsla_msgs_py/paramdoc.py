"""The README's node parameter tables, generated from the node specs (no ROS import).

``python -m tsla_msgs_py.paramdoc --check`` exits 1 if the section of ``README.md``
between :data:`BEGIN` and :data:`END` differs from what the specs give;
``--write`` rewrites that section (and nothing else).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

from tsla_msgs_py.errors import StaleReadmeError
from tsla_msgs_py.paramspec import ParamSpec

BEGIN = "<!-- params:begin -->"
END = "<!-- params:end -->"
SPEC_MODULES = ("tsla_plant.node_spec", "tsla_controllers.node_specs", "tsla_tools.nodes.specs",
                "tsla_tools.view.spec")
"""Modules with a ``SPECS`` tuple: every node of the graph, in the README's order."""
README = Path(__file__).resolve().parents[4] / "README.md"


def all_specs() -> list[ParamSpec]:
    """Every node spec of the workspace (see :data:`SPEC_MODULES`)."""
    out: list[ParamSpec] = []
    for name in SPEC_MODULES:
        out.extend(importlib.import_module(name).SPECS)
    return out


def render(specs: Iterable[ParamSpec]) -> str:
    """The generated section (without the markers)."""
    parts = ["Generated from the node specs by `python -m tsla_msgs_py.paramdoc --write`; "
             "`ros2 param describe` shows the same descriptions and ranges. *live*: "
             "settable while the node runs; *start-up*: read-only once started. An invalid "
             "value is refused with the reason, at start-up (exit code 2) and when set live."]
    for spec in specs:
        run = f"`ros2 run {spec.package} {spec.executable}`" if spec.package else ""
        parts.append(f"#### `{spec.node}` ({run}): {spec.summary}".replace(" (): ", ": "))
        parts.append(spec.markdown_table())
    return "\n\n".join(parts)


def replace_section(text: str, body: str) -> str:
    """``text`` with the part between the markers replaced by ``body``."""
    try:
        head, rest = text.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
    except ValueError:
        raise StaleReadmeError(f"the README has no {BEGIN} ... {END} section") from None
    return f"{head}{BEGIN}\n{body}\n{END}{tail}"


def check(readme: Path = README, specs: Iterable[ParamSpec] | None = None) -> None:
    """Raise :class:`StaleReadmeError` if the README's tables are not the specs'."""
    text = readme.read_text(encoding="utf-8")
    if replace_section(text, render(all_specs() if specs is None else specs)) != text:
        raise StaleReadmeError(f"the parameter tables of {readme} are stale: run "
                               "`.venv/bin/python -m tsla_msgs_py.paramdoc --write`")


def write(readme: Path = README, specs: Iterable[ParamSpec] | None = None) -> bool:
    """Rewrite the section; True if the file changed."""
    text = readme.read_text(encoding="utf-8")
    new = replace_section(text, render(all_specs() if specs is None else specs))
    if new != text:
        readme.write_text(new, encoding="utf-8")
    return new != text


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tsla_msgs_py.paramdoc",
                                     description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="exit 1 if the README is stale")
    mode.add_argument("--write", action="store_true", help="rewrite the README's section")
    parser.add_argument("--readme", type=Path, default=README)
    args = parser.parse_args(argv)
    try:
        if args.check:
            check(args.readme)
        else:
            print(f"{args.readme}: {'updated' if write(args.readme) else 'up to date'}")
    except (StaleReadmeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
