"""Package templates for ``tsla new``: a controller plugin as an ament_python package.

:func:`controller_files` renders the templates of ``scaffold/controller/*.tmpl``
(:class:`string.Template`, ``${name}``-style fields) into the files of one package::

    <package>/
      package.xml  setup.py  setup.cfg  README.md  resource/<package>
      <package>/__init__.py  <package>/law.py  test/test_law.py

``setup.py`` declares the entry point ``<name> = <package>.law:RECORD`` in the group
``tsla.controllers`` and a console script ``<name>`` that runs the generic controller node
for it. Plain text, no ROS or numpy import.
"""

from __future__ import annotations

import string
from dataclasses import dataclass
from pathlib import Path

TEMPLATES = Path(__file__).resolve().parent / "controller"
"""The folder of the controller package's templates."""

LAYOUT: tuple[tuple[str, str], ...] = (
    ("package.xml.tmpl", "package.xml"),
    ("setup.py.tmpl", "setup.py"),
    ("setup.cfg.tmpl", "setup.cfg"),
    ("README.md.tmpl", "README.md"),
    ("", "resource/{package}"),
    ("__init__.py.tmpl", "{package}/__init__.py"),
    ("law.py.tmpl", "{package}/law.py"),
    ("test_law.py.tmpl", "test/test_law.py"),
)
"""(template file, path in the package); an empty template is an empty file (the ament
index marker)."""


@dataclass(frozen=True)
class ControllerPackage:
    """What a controller package's templates are filled with.

    Attributes
    ----------
    name : str
        The controller's registry name (``tsla_controllers.registry.NAME_PATTERN``).
    package : str
        The ROS package and Python import name.
    display : str
        The report's name of the controller.
    class_name : str
        The law's class name.
    """

    name: str
    package: str
    display: str
    class_name: str

    @classmethod
    def for_name(cls, name: str) -> ControllerPackage:
        """The package of the controller ``name``: ``tsla_<name>`` (``<name>`` if it starts
        with ``tsla_``), displayed as ``name`` in capitals, law class ``<Name>Law``."""
        package = name if name.startswith("tsla_") else f"tsla_{name}"
        camel = "".join(part.capitalize() for part in name.split("_") if part)
        return cls(name=name, package=package, display=name.upper(),
                   class_name=f"{camel}Law")

    def fields(self) -> dict[str, str]:
        return {"name": self.name, "package": self.package, "display": self.display,
                "class_name": self.class_name}


def controller_files(pkg: ControllerPackage) -> dict[str, str]:
    """Relative path (``/``-separated) -> text of every file of the package."""
    out: dict[str, str] = {}
    for template, path in LAYOUT:
        text = ""
        if template:
            raw = (TEMPLATES / template).read_text(encoding="utf-8")
            text = string.Template(raw).substitute(pkg.fields())
        out[path.format(package=pkg.package)] = text
    return out


def write_package(root: Path, files: dict[str, str]) -> list[Path]:
    """Write ``files`` under ``root`` (folders made as needed); the paths written."""
    written = []
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written
