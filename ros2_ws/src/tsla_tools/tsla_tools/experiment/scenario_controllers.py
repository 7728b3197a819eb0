"""The scenario's ``controllers:`` and ``external:`` keys (used by :mod:`.scenario_schema`).

``controllers`` are registered names (:mod:`tsla_controllers.registry`) but a ``needs_model``
one other than ``anfis``, or names listed in ``external``: controllers run by a node of the
user's own (docs/external.md), which need no registry record. An external name is a
controller name (:data:`~tsla_controllers.registry.NAME_PATTERN`), neither the mux's
``none`` nor ``anfis`` (the model the experiment trains and starts itself), and one of
``controllers``.
"""

from __future__ import annotations

from tsla_controllers import registry
from tsla_tools.experiment import schema as s
from tsla_tools.experiment.scenario_parts import STUDENT

OWN_NODE = "a node of your own that the experiment must not start: list it under external"


def parse_external(v: object, controllers: object, p: s.Problems) -> tuple[str, ...]:
    """Check ``external:`` (``controllers``: the raw ``controllers:`` value); the valid
    names, each once."""
    if v is None:
        return ()
    if not isinstance(v, list):
        p.add("external", f"expected a list of controller names run by a node of your own "
              f"(docs/external.md), e.g. [mine], got {s.tname(v)}")
        return ()
    listed = controllers if isinstance(controllers, list) else []
    out: list[str] = []
    for i, c in enumerate(v):
        path = s.join("external", i)
        name = s.string(c, path, p)
        if name is None:
            continue
        if name in out:
            p.add(path, f"{name!r} is listed twice")
        elif not registry.NAME_PATTERN.match(name) or name == registry.MUX_NONE:
            p.add(path, f"{s.brief(name)} is not a controller name: use lower case letters, "
                  f"digits and _, starting with a letter (not {registry.MUX_NONE!r})")
        elif name == STUDENT:
            p.add(path, f"{name!r} is the controller the experiment trains and starts "
                  "itself: remove it from external")
        elif name not in listed:
            p.add(path, f"{name!r} is not among the controllers: add it to controllers, or "
                  "remove it here")
        else:
            out.append(name)
    return tuple(out)


def parse_controllers(v: object, p: s.Problems, external: tuple[str, ...] = ()
                      ) -> tuple[str, ...]:
    """Check ``controllers:`` (``external``: the valid ``external:`` names, which need no
    registry record)."""
    known = registry.names()
    if not isinstance(v, list) or not v:
        p.add("controllers", f"expected a non-empty list of controller names "
              f"({', '.join(known)}), got {s.tname(v)}")
        return ()
    out: list[str] = []
    for i, c in enumerate(v):
        path = s.join("controllers", i)
        if not isinstance(c, str):
            s.string(c, path, p, known)
            continue
        name = c
        if name in out:
            p.add(path, f"{name!r} is listed twice")
        elif name in external:
            out.append(name)  # its law is outside the project: no record needed
        elif name not in known:
            p.add(path, f"{s.brief(name)} is not one of {', '.join(known)} ({OWN_NODE})",
                  hint=s.nearest(name, known))
        elif registry.get(name).needs_model and name != STUDENT:
            p.add(path, f"{name!r} needs a trained model file, and the experiment trains "
                  f"only the {STUDENT} controller: run {name} outside the experiment "
                  f"(tsla up), or remove it from controllers")
        else:
            out.append(name)
    return tuple(out)
