"""``tsla new controller NAME``: scaffold a controller plugin package.

The package (:mod:`tsla_tools.scaffold`) is an ament_python package whose ``setup.py``
registers ``NAME = <package>.law:RECORD`` in the entry-point group ``tsla.controllers``;
its law is an LQR state feedback on the plant's nominal model, so the controller balances
as generated, and its test passes as generated. By default it goes into the project's
``ros2_ws/src``, where ``make setup`` (``colcon build``) installs it beside the project's
own packages and every ``tsla`` command then finds it.

Refused with one line (exit code 2), writing nothing: a name that is not a controller name,
a name already registered, a package name another Python package already has, an existing
folder without ``--overwrite``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from tsla_tools.errors import UsageError

HELP = "scaffold a controller plugin package (tsla new controller NAME)"


def default_dir() -> Path:
    """Where packages go: ``$TSLA_WORKSPACE/src``, else the project's ``ros2_ws/src``
    (found from this file), else the current folder."""
    if os.environ.get("TSLA_WORKSPACE"):
        return Path(os.environ["TSLA_WORKSPACE"]) / "src"
    for parent in Path(__file__).resolve().parents:
        if parent.name == "ros2_ws":
            return parent / "src"
    return Path.cwd()


def _inside(path: str | None, folder: Path) -> bool:
    if not path:
        return False
    try:
        Path(path).resolve().relative_to(folder.resolve())
    except ValueError:
        return False
    return True


def check_new_controller(name: str, target: Path, package: str, overwrite: bool) -> None:
    """Refuse what ``tsla new controller`` must not write (module docstring).

    Raises
    ------
    UsageError
        One line naming the value and what to do.
    """
    import importlib.util

    from tsla_controllers import registry

    if not registry.NAME_PATTERN.match(name) or name == registry.MUX_NONE:
        raise UsageError(f"{name!r} is not a controller name: use lower case letters, digits "
                         "and _, starting with a letter (at most 63; not 'none'), e.g. mine")
    if target.exists() and not target.is_dir():
        raise UsageError(f"{target} exists and is not a folder: give another --dir")
    if target.exists() and any(target.iterdir()) and not overwrite:
        raise UsageError(f"{target} already exists: give --overwrite to write over it, or "
                         "another --dir")
    if registry.known(name):
        where = registry.source(name)
        if not (overwrite and f"= {package}." in where):
            raise UsageError(f"a controller named {name!r} is already registered ({where}): "
                             "choose another name")
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and not _inside(spec.origin, target):
        raise UsageError(f"the Python package {package!r} already exists ({spec.origin}): "
                         "choose another controller name")


def run(args: argparse.Namespace) -> int:
    from tsla_tools.scaffold import ControllerPackage, controller_files, write_package

    pkg = ControllerPackage.for_name(args.name)
    root = Path(args.dir).expanduser() if args.dir else default_dir()
    target = root / pkg.package
    check_new_controller(args.name, target, pkg.package, args.overwrite)
    write_package(target, controller_files(pkg))
    print(f"created {target}: the controller {pkg.name!r} (entry point {pkg.name} = "
          f"{pkg.package}.law:RECORD, group tsla.controllers)")
    print(f"  law:  {target / pkg.package / 'law.py'}  (LQR on the nominal model: it balances "
          "as generated)")
    print(f"  test: cd {target} && pytest")
    print("next: make setup (or colcon build in ros2_ws; or pip install -e "
          f"{target}), then")
    print(f"  tsla up --controllers lqr,{pkg.name} --controller lqr")
    print(f"  tsla switch {pkg.name}")
    return 0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("new", help=HELP, description="Scaffold a package of your own.")
    kinds = p.add_subparsers(dest="kind", metavar="KIND", required=True)
    c = kinds.add_parser(
        "controller", help="an ament_python package with a control law registered in the "
        "entry-point group tsla.controllers",
        description="Scaffold an ament_python package <dir>/tsla_NAME with the law (an LQR "
        "state feedback on the plant's nominal model: it balances as generated), its "
        "parameter spec, its entry point NAME = tsla_NAME.law:RECORD (group "
        "tsla.controllers), a console script running it as a ROS node, a test that passes "
        "as generated, and a README.")
    c.add_argument("name", metavar="NAME", help="the controller's name (lower case letters, "
                   "digits, _): node, mux channel and scenario key")
    c.add_argument("--dir", help="folder to create the package in (default: the project's "
                   "ros2_ws/src, which make setup / colcon build installs)")
    c.add_argument("--overwrite", action="store_true",
                   help="write over an existing package folder")
    c.set_defaults(func=run)
