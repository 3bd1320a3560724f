"""Figures of a measurement plan: predicted accuracy against the number of poses."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from iwr_calib.present.plots import _figure, save_png


def plot_accuracy_curve(curve: Sequence[dict], *, planned: int | None = None, title: str | None = None, path=None,
                        force: bool = False, inputs=()):
    """Predicted held-out RMS position error (um) of planned and random sets against their size.

    ``curve``: the ``curve`` entries of ``plan.json`` (``n_poses``, ``plan_rms_m``,
    ``random_median_rms_m``); ``planned`` marks the size chosen.
    """
    fig = _figure(6.0, 3.6)
    ax = fig.add_subplot(1, 1, 1)
    n = np.array([c["n_poses"] for c in curve], dtype=float)

    def um(key):
        return np.array([np.nan if c.get(key) is None else c[key] * 1e6 for c in curve])

    ax.plot(n, um("plan_rms_m"), "o-", color="tab:blue", label="planned poses")
    ax.plot(n, um("random_median_rms_m"), "s--", color="tab:gray", label="random poses (median)")
    if planned is not None:
        ax.axvline(planned, color="tab:red", lw=0.8, ls=":", label=f"plan: {planned} poses")
    ax.set_xlabel("number of measured poses")
    ax.set_ylabel("predicted held-out position error, rms (um)")
    if np.any(np.isfinite(um("plan_rms_m")) & (um("plan_rms_m") > 0)):
        ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title(title or "Predicted accuracy after calibration")
    if path is not None:
        save_png(fig, path, force=force, inputs=inputs)
    return fig
