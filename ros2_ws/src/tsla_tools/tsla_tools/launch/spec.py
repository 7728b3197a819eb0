"""What a graph brings up (:class:`GraphSpec`), checked before anything starts (no ROS import)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from tsla_controllers import registry
from tsla_controllers.errors import UnknownControllerError
from tsla_msgs_py.formats import ParamValues
from tsla_tools.errors import UsageError


@dataclass
class GraphSpec:
    """What to bring up.

    Attributes
    ----------
    mode : str
        ``realtime`` or ``lockstep``.
    controllers : list of str
        Controller nodes to start (``anfis`` needs ``anfis_model``).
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
    hardware : str or None
        The plant's ``hardware.profile`` (``ideal`` or ``ip02``).
    compose : bool
        Run the loop's nodes in one process under one executor (:data:`COMPOSED`):
        :meth:`Graph.composed` says which.
    """

    mode: str = "realtime"
    controllers: list[str] = field(default_factory=lambda: ["lqr", "pi", "pid"])
    active: str = "lqr"
    params_file: str | None = None
    node_params: dict[str, ParamValues] = field(default_factory=dict)
    anfis_model: str | None = None
    record: str | None = None
    disturbance: bool = True
    log_dir: str | None = None
    view: bool = False
    hardware: str | None = None
    compose: bool = False

    def validate(self) -> None:
        if self.mode not in ("realtime", "lockstep"):
            raise UsageError(f"mode={self.mode!r}: use realtime or lockstep")
        for c in self.controllers:
            if c not in registry.NAMES:
                raise UsageError(str(UnknownControllerError(c, registry.NAMES)))
        if "anfis" in self.controllers and not self.anfis_model:
            raise UsageError("the anfis controller needs a model: --anfis-model PATH")
        if self.active not in [*self.controllers, "none"]:
            raise UsageError(f"active controller {self.active!r} is not started; started: "
                             f"{', '.join(self.controllers)}")
        if self.params_file and not Path(self.params_file).is_file():
            raise UsageError(f"parameter file {self.params_file} does not exist")
        if self.record and Path(self.record).exists() and any(Path(self.record).iterdir()):
            raise UsageError(f"record directory {self.record} already exists and is not "
                             "empty: choose a new directory (bags are never overwritten)")
