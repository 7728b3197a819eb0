"""The learning curve: per-epoch training / checking RMSE and the step size (PNG)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tsla_tools.errors import TrainDataError
from tsla_tools.figure import new_figure, save_png
from tsla_tools.training.records import TrainingSummary


def plot_path_for(model_path: str | os.PathLike[str]) -> Path:
    """Learning-curve PNG beside the model: ``<stem>_learning.png``."""
    p = Path(model_path)
    return p.with_name(p.stem + "_learning.png")


def plot_learning_curve(summary: TrainingSummary, path: str | os.PathLike[str],
                        title: str = "ANFIS learning curve") -> Path:
    """PNG of the per-epoch RMSE (training, checking) and the step size."""
    fig = new_figure((7.0, 5.5))
    ax, ax2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    ep = np.arange(1, len(summary.train_rmse) + 1)
    ax.plot(ep, summary.train_rmse, "o-", ms=3, label="training RMSE")
    if summary.check_rmse:
        ax.plot(ep, summary.check_rmse, "s-", ms=3, label="checking RMSE")
        ax.axvline(summary.best_epoch, color="0.5", ls="--", lw=1,
                   label=f"returned model (epoch {summary.best_epoch})")
    ax.set_ylabel(f"RMSE of {summary.output_name}")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax2.plot(ep, summary.step_sizes, "-", color="C2", label="step size")
    ax2.set_xlabel("epoch")
    ax2.set_ylabel("step size")
    ax2.grid(True, alpha=0.3)
    ax2.legend()
    try:
        return save_png(fig, path)
    except OSError as exc:
        raise TrainDataError(
            f"cannot write the learning curve {os.fspath(path)!r}: {exc}") from None
