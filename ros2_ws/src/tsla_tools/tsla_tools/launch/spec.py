"""What a graph brings up (:class:`GraphSpec`), checked before anything starts (no ROS import)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tsla_controllers import registry
from tsla_controllers.errors import UnknownControllerError
from tsla_msgs_py.formats import ParamValues
from tsla_tools.errors import UsageError


def default_graph() -> list[str]:
    """The controllers a graph runs when none are named
    (:data:`tsla_controllers.node_specs.DEFAULT_GRAPH`)."""
    from tsla_controllers.node_specs import DEFAULT_GRAPH

    return list(DEFAULT_GRAPH)


def builtin_default() -> str:
    """:data:`tsla_controllers.node_specs.DEFAULT_ACTIVE` (imported when first needed: the
    command line starts without the laws' numerics)."""
    from tsla_controllers.node_specs import DEFAULT_ACTIVE

    return DEFAULT_ACTIVE


def default_active(controllers: list[str]) -> str:
    """The controller that drives a graph of ``controllers`` when none is named: the
    built-in default (:func:`builtin_default`) if it is among them, else the first."""
    default = builtin_default()
    return default if default in controllers or not controllers else controllers[0]


@dataclass
class GraphSpec:
    """What to bring up.

    Attributes
    ----------
    mode : str
        ``realtime`` or ``lockstep``.
    controllers : list of str
        Controllers of the graph, registered names (a record with ``needs_model`` needs a
        ``model``: ``anfis_model`` for ``anfis``) or ``external`` ones.
    active : str
        The mux's initial controller.
    params_file : str or None
        One ROS 2 YAML file (``/**: ros__parameters:``) passed to every node.
    node_params : dict
        Extra ``-p`` parameters per node name.
    anfis_model : str or None
        Model path for the ``anfis`` node.
    record : str or None
        Record every topic into this new bag directory.
    disturbance : bool
        Start the disturbance node.
    log_dir : str or None
        Where each node's output goes (a temporary folder by default).
    view : bool
        Start the view node (the browser page and the ``visualization`` markers); its
        ``port`` and ``bind`` go in ``node_params["view"]``.
    foxglove : bool
        Start the Foxglove link (:mod:`tsla_tools.nodes.foxglove_node`); its ``port`` and
        ``bind`` go in ``node_params["foxglove"]``.
    hardware : str or None
        The plant's ``hardware.profile`` (``ideal`` or ``ip02``).
    compose : bool
        Run the loop's nodes in one process under one executor (:data:`COMPOSED`):
        :meth:`Graph.composed` says which.
    external : list of str
        Controllers of ``controllers`` that run outside the launcher (any language, started
        by hand, ``docs/external.md``): not started; the mux listens to their topics. They
        need no registry record.
    external_plant : bool
        The plant (a rig's driver, or a plant started by hand) runs outside the launcher:
        not started.
    """

    mode: str = "realtime"
    controllers: list[str] = field(default_factory=lambda: default_graph())
    active: str = ""
    params_file: str | None = None
    node_params: dict[str, ParamValues] = field(default_factory=dict)
    anfis_model: str | None = None
    record: str | None = None
    disturbance: bool = True
    log_dir: str | None = None
    view: bool = False
    foxglove: bool = False
    hardware: str | None = None
    compose: bool = False
    external: list[str] = field(default_factory=list)
    external_plant: bool = False

    def __post_init__(self) -> None:
        if not self.active:
            self.active = default_active(self.controllers)

    def fallback(self) -> str:
        """The mux's fallback: the built-in default (:func:`builtin_default`) if the graph
        runs it, else the active controller."""
        default = builtin_default()
        return default if default in self.controllers else self.active

    def model_of(self, name: str) -> str | None:
        """The model file given to controller ``name`` (``model`` in its node parameters;
        ``anfis_model`` for ``anfis``), or None."""
        given = self.node_params.get(name, {}).get("model")
        if given:
            return str(given)
        return self.anfis_model if name == "anfis" and self.anfis_model else None

    def started_controllers(self) -> list[str]:
        """The controllers the launcher starts (not the external ones)."""
        return [c for c in self.controllers if c not in self.external]

    def validate(self) -> None:
        if self.mode not in ("realtime", "lockstep"):
            raise UsageError(f"mode={self.mode!r}: use realtime or lockstep")
        twice = sorted({c for c in self.controllers if self.controllers.count(c) > 1})
        if twice:
            raise UsageError(f"controllers: {', '.join(twice)} listed twice "
                             f"({','.join(self.controllers)}): name each controller once")
        for c in self.external:
            if c not in self.controllers:
                raise UsageError(f"external controller {c!r} is not among the controllers "
                                 f"({', '.join(self.controllers)}): add it to --controllers")
            if not registry.NAME_PATTERN.match(c) or c == registry.MUX_NONE:
                raise UsageError(f"external controller name {c!r} is not a controller name "
                                 "(lower case letters, digits and _, starting with a letter)")
        for c in self.controllers:
            if c in self.external:
                continue
            if not registry.known(c):
                unknown = UnknownControllerError(c, registry.names(), registry.nearest(c))
                raise UsageError(f"{unknown} (a node of your own that the launcher must not "
                                 f"start: --external {c})")
            if registry.get(c).needs_model and not self.model_of(c):
                raise UsageError(f"the {c} controller needs a model: "
                                 + ("--anfis-model PATH" if c == "anfis" else
                                    f"--set {c}:model=PATH"))
        if self.active not in [*self.controllers, "none"]:
            raise UsageError(f"active controller {self.active!r} is not started; started: "
                             f"{', '.join(self.controllers)}")
        if self.params_file and not Path(self.params_file).is_file():
            raise UsageError(f"parameter file {self.params_file} does not exist")
        if self.record and Path(self.record).exists() and any(Path(self.record).iterdir()):
            raise UsageError(f"record directory {self.record} already exists and is not "
                             "empty: choose a new directory (bags are never overwritten)")
