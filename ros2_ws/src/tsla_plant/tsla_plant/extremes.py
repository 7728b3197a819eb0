"""The plant's extremes: the largest |phi| and |x| per diagnostics window and over the run,
and the plant time the pendulum fell.

The window values answer "how is it now"; the run values (since start-up or the last
``~/reset``) answer "how far did it go", and a reader that joined late or lost a window
still reads them from any later diagnostics message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

FALLEN_DEG = 90.0
"""|phi| past which the pendulum has fallen (the study's and the metrics' divergence)."""


@dataclass
class Extremes:
    """Running maxima of ``|phi|`` [rad] (from upright) and ``|x|`` [m]."""

    window_phi: float = 0.0
    window_x: float = 0.0
    run_phi: float = 0.0
    run_x: float = 0.0
    fallen_at: float | None = None
    """Plant time [s] ``|phi|`` first passed :data:`FALLEN_DEG`, or None."""

    def update(self, phi: float, x: float, t: float) -> bool:
        """Take one tick's ``|phi|`` [rad], ``|x|`` [m] at plant time ``t`` [s]; True on the
        tick the pendulum falls."""
        self.window_phi = max(self.window_phi, phi)
        self.run_phi = max(self.run_phi, phi)
        self.window_x = max(self.window_x, x)
        self.run_x = max(self.run_x, x)
        if self.fallen_at is None and phi > math.radians(FALLEN_DEG):
            self.fallen_at = t
            return True
        return False

    def take(self) -> dict[str, float | bool]:
        """The diagnostics values [deg, m, s]; the window restarts."""
        values: dict[str, float | bool] = {
            "fallen": self.fallen_at is not None,
            "fallen_at_s": -1.0 if self.fallen_at is None else self.fallen_at,
            "max_abs_phi_deg_window": round(math.degrees(self.window_phi), 4),
            "max_abs_x_m_window": round(self.window_x, 5),
            "max_abs_phi_deg_run": round(math.degrees(self.run_phi), 4),
            "max_abs_x_m_run": round(self.run_x, 5)}
        self.window_phi = self.window_x = 0.0
        return values

    def reset(self) -> None:
        """After ``~/reset``: a new run (the window keeps what it saw)."""
        self.run_phi = self.run_x = 0.0
        self.fallen_at = None
