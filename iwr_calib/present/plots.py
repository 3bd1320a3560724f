"""Figures of a calibration: per-pose errors, error histograms, DE convergence, identifiability,
identified versus true parameters.

Every function returns a :class:`matplotlib.figure.Figure` drawn on the Agg canvas (no pyplot,
no display, nothing left in pyplot's registry) and, with ``path``, also writes it as a PNG
atomically (:func:`iwr_calib.measure.csvio.atomic_write_bytes`; an existing file is replaced only with
``force``).  :func:`png_bytes` gives the PNG without writing it (to embed in a report).

Inputs are SI (m, rad); figures show millimetres and degrees (parameters: mm and mdeg, see
:func:`display_unit`).  Per-pose errors are the dicts of :func:`iwr_calib.calibrate.validate.pose_errors`
(``position_vectors`` (N, 3) m, ``position`` (N,) m, ``rotation`` (N,) rad, ``legs`` (N, 6) m,
optionally ``rotation_vectors`` (N, 3) rad), one bar group per pose as in the thesis' Figures
20-21 (position errors of the 25 validation poses before and after calibration) and 25-30
(leg errors of the Solidworks poses).
"""

from __future__ import annotations

import io as _stdio
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from iwr_calib.errors import DataError
from iwr_calib.files import atomic_write_bytes

__all__ = ["png_bytes", "save_png", "display_unit", "rotation_vectors", "plot_pose_errors",
           "plot_error_histograms", "plot_convergence", "plot_singular_values", "plot_parameter_comparison"]

MM = 1e3
DEG = 180.0 / math.pi
COMPONENT_COLORS = ("#d62728", "#2ca02c", "#1f77b4")  # x, y, z as the meshcat triads
NORM_COLOR = "#444444"
LEG_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
BEFORE_COLOR, AFTER_COLOR, TRUE_COLOR = "#c44e52", "#4c72b0", "#55a868"
DPI = 100


# ----------------------------------------------------------------------------- output
def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure, dpi: int = DPI) -> bytes:
    """The figure as PNG bytes (no ``Software`` metadata, so no URL inside)."""
    buf = _stdio.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def save_png(fig: Figure, path, *, force: bool = False, inputs=(), dpi: int = DPI) -> Path:
    """Write the figure as a PNG atomically; refuses inputs, and existing files unless ``force``."""
    return atomic_write_bytes(path, png_bytes(fig, dpi), force=force, inputs=inputs)


def _finish(fig: Figure, path, force: bool) -> Figure:
    if path is not None:
        save_png(fig, path, force=force)
    return fig


# ----------------------------------------------------------------------------- units
def display_unit(param, kinds: Sequence[str] | None = None) -> tuple[float, str]:
    """Display factor and unit of a parameter (a :class:`~iwr_calib.calibrate.parameters.Parameter` or
    its CAL.json dict): lengths in mm, angles in mdeg, unitless components (POE twist
    directions) in units of 1e-3.  ``kinds`` (the four carriage joint kinds) tells the
    translational part of a revolute joint's twist (m) from a prismatic joint's direction (1).
    """
    if isinstance(param, Mapping):
        element, unit = param.get("element", ""), param.get("unit", "")
    else:
        element, unit = param.element, param.unit
    if unit == "m|1":  # twist v: m for revolute joints, a unit direction for prismatic ones
        revolute = None
        if kinds is not None and element[:1] == "q" and element[1:].isdigit():
            revolute = kinds[int(element[1:]) - 1] == "revolute"
        unit = "m" if revolute else "1" if revolute is not None else "m|1"
    if unit == "m":
        return MM, "mm"
    if unit == "rad":
        return 1e3 * DEG, "mdeg"
    if unit == "1":
        return 1e3, "1e-3"
    return 1e3, "1e-3 (m or 1)"


def rotation_vectors(predicted: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Orientation errors as rotation vectors (N, 3) rad, ``log(R_ref^T R_pred)`` (tool axes)."""
    from iwr_calib.model.se3 import log3

    Rp = np.asarray(predicted, float)[..., :3, :3]
    Rr = np.asarray(reference, float)[..., :3, :3]
    return log3(np.einsum("...ji,...jk->...ik", Rr, Rp))


# ----------------------------------------------------------------------------- per-pose errors
_QUANTITIES = ("position", "orientation", "legs")


def _pose_series(err: Mapping, quantity: str):
    """(components (N, k) in display units, their names, colours, norm (N,) or None, unit)."""
    if quantity == "position":
        comp = np.asarray(err["position_vectors"], float) * MM
        return comp, ("dx", "dy", "dz"), COMPONENT_COLORS, np.asarray(err["position"], float) * MM, "mm"
    if quantity == "orientation":
        rot = np.asarray(err["rotation"], float) * DEG
        if err.get("rotation_vectors") is not None:
            comp = np.asarray(err["rotation_vectors"], float) * DEG
            return comp, ("rx", "ry", "rz"), COMPONENT_COLORS, rot, "deg"
        return rot[:, None], ("angle",), (NORM_COLOR,), None, "deg"
    if quantity == "legs":
        legs = np.asarray(err["legs"], float) * MM
        return legs, tuple(f"l{i + 1}" for i in range(legs.shape[1])), LEG_COLORS, None, "mm"
    raise DataError(f"unknown error quantity {quantity!r}: choose one of {', '.join(_QUANTITIES)}")


def _bar_groups(ax, comp, names, colors, norm, unit, labels, title):
    n, k = comp.shape
    x = np.arange(n)
    width = 0.8 / k
    for j in range(k):
        ax.bar(x - 0.4 + (j + 0.5) * width, np.nan_to_num(comp[:, j]), width, color=colors[j % len(colors)],
               label=names[j])
    if norm is not None:
        ax.plot(x, norm, linestyle="none", marker="_", markersize=max(4.0, 120.0 / max(n, 1)), mew=2,
                color=NORM_COLOR, label="norm")
    ax.axhline(0, color="#888888", lw=0.6)
    ax.set_xticks(x)
    step = max(1, int(math.ceil(n / 30)))
    ax.set_xticklabels([str(lab) if i % step == 0 else "" for i, lab in enumerate(labels)], fontsize=7)
    ax.set_xlim(-0.6, n - 0.4)
    ax.set_ylabel(unit)
    finite = np.abs(comp[np.isfinite(comp)])
    stat = ""
    if norm is not None and np.any(np.isfinite(norm)):
        v = norm[np.isfinite(norm)]
        stat = f"  (rms {np.sqrt(np.mean(v ** 2)):.4g} {unit}, max {v.max():.4g} {unit})"
    elif finite.size:
        stat = f"  (rms {np.sqrt(np.mean(finite ** 2)):.4g} {unit}, max |.| {finite.max():.4g} {unit})"
    ax.set_title(title + stat, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncol=min(k + 1, 7), loc="upper right")


def plot_pose_errors(before: Mapping | None, after: Mapping | None = None, *, quantity: str = "position",
                     labels: Sequence | None = None, title: str | None = None, path=None,
                     force: bool = False) -> Figure:
    """Per-pose errors, one bar group per pose: ``before`` above, ``after`` below (own scales).

    ``quantity``: ``position`` (dx, dy, dz predicted minus measured in M, mm, and the norm),
    ``orientation`` (rotation-vector components when ``rotation_vectors`` is given, else the
    angle, deg) or ``legs`` (l1..l6 predicted minus measured, mm).  ``labels``: one per pose
    (e.g. data row numbers; default 1..N).
    """
    panels = [(e, t) for e, t in ((before, "before calibration"), (after, "after calibration")) if e is not None]
    if not panels:
        raise DataError("plot_pose_errors needs 'before' and/or 'after' errors")
    fig = _figure(max(6.0, min(16.0, 3.0 + 0.28 * len(np.asarray(panels[0][0]["position"])))), 2.7 * len(panels))
    axes = fig.subplots(len(panels), 1, squeeze=False)[:, 0]
    for ax, (err, what) in zip(axes, panels):
        comp, names, colors, norm, unit = _pose_series(err, quantity)
        labs = list(labels) if labels is not None else list(range(1, len(comp) + 1))
        if len(labs) != len(comp):
            raise DataError(f"{len(labs)} labels for {len(comp)} poses")
        _bar_groups(ax, comp, names, colors, norm, unit, labs, f"{quantity} errors {what}")
    axes[-1].set_xlabel("pose")
    if title:
        fig.suptitle(title, fontsize=11)
    return _finish(fig, path, force)


def plot_error_histograms(before: Mapping | None, after: Mapping | None = None, *, bins: int = 20,
                          title: str | None = None, path=None, force: bool = False) -> Figure:
    """Histograms of position error norms (mm), orientation error angles (deg) and leg errors
    (mm): one row for ``before``, one for ``after`` (each on its own scale).  Errors without
    ``legs`` (serial robots) get the first two columns only."""
    rows = [(e, t) for e, t in ((before, "before"), (after, "after")) if e is not None]
    if not rows:
        raise DataError("plot_error_histograms needs 'before' and/or 'after' errors")
    legs = all(e.get("legs") is not None for e, _ in rows)
    fig = _figure(10.0 if legs else 7.0, 2.6 * len(rows))
    axes = fig.subplots(len(rows), 3 if legs else 2, squeeze=False)
    for r, (err, what) in enumerate(rows):
        color = BEFORE_COLOR if what == "before" else AFTER_COLOR
        series = [(np.asarray(err["position"], float) * MM, "position error (mm)"),
                  (np.asarray(err["rotation"], float) * DEG, "orientation error (deg)")]
        if legs:
            series.append((np.asarray(err["legs"], float).ravel() * MM, "leg error (mm)"))
        for c, (v, label) in enumerate(series):
            ax = axes[r, c]
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=bins, color=color, alpha=0.85)
                ax.set_title(f"{what}: rms {np.sqrt(np.mean(v ** 2)):.3g}, n = {v.size}", fontsize=9)
            else:
                ax.text(0.5, 0.5, "not measured", ha="center", va="center", transform=ax.transAxes)
                ax.set_title(what, fontsize=9)
            ax.set_xlabel(label, fontsize=8)
            ax.grid(alpha=0.3)
        axes[r, 0].set_ylabel("poses")
    if title:
        fig.suptitle(title, fontsize=11)
    return _finish(fig, path, force)


# ----------------------------------------------------------------------------- convergence
def _history_arrays(history) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(history, "history"):  # a Calibration
        history = history.history
    if isinstance(history, Mapping) and "history" in history:  # a CAL.json dict
        history = history["history"]
    history = list(history or [])
    if not history:
        raise DataError("no convergence history (the calibration did not use differential evolution)")
    if isinstance(history[0], Mapping):
        gen = np.array([h.get("generation", i + 1) for i, h in enumerate(history)], float)
        cost = np.array([h["cost"] for h in history], float)
    else:
        cost = np.asarray(history, float).ravel()
        gen = np.arange(1, len(cost) + 1, dtype=float)
    return gen, cost


def plot_convergence(history, *, title: str | None = None, path=None, force: bool = False) -> Figure:
    """Best DE cost per generation on a log scale (``Calibration.history`` or CAL.json ``history``:
    dicts with ``generation`` and ``cost``; or a plain sequence of costs).  The cost is the sum
    of squared residuals normalised by the stated noise, so ~ the number of residuals at the
    noise floor."""
    gen, cost = _history_arrays(history)
    fig = _figure(7.0, 3.4)
    ax = fig.add_subplot()
    pos = cost > 0
    ax.semilogy(gen[pos], cost[pos], color=AFTER_COLOR, lw=1.5)
    ax.set_xlabel("generation")
    ax.set_ylabel("best cost (sum of squared normalised residuals)")
    ax.set_title(title or f"differential evolution: {len(gen)} generations, final cost {cost[-1]:.4g}", fontsize=10)
    ax.grid(which="both", alpha=0.3)
    return _finish(fig, path, force)


# ----------------------------------------------------------------------------- identifiability
def plot_singular_values(singular_values, *, rtol: float = 1e-8, rank: int | None = None, title: str | None = None,
                         path=None, force: bool = False) -> Figure:
    """Singular values of the column-scaled identification Jacobian (log scale), the rank
    threshold ``rtol * sigma_max`` marked; values below it are the unidentifiable directions."""
    s = np.sort(np.asarray(singular_values, float).ravel())[::-1]
    if s.size == 0:
        raise DataError("no singular values to plot")
    thr = rtol * s[0]
    if rank is None:
        rank = int(np.sum(s > thr))
    floor = max(thr * 1e-3, s[s > 0].min() * 0.3 if np.any(s > 0) else thr * 1e-3)
    shown = np.where(s > 0, s, floor)
    fig = _figure(7.0, 3.4)
    ax = fig.add_subplot()
    idx = np.arange(1, len(s) + 1)
    ok = s > thr
    ax.semilogy(idx[ok], shown[ok], "o", color=AFTER_COLOR, ms=4, label=f"identifiable ({int(ok.sum())})")
    if np.any(~ok):
        ax.semilogy(idx[~ok], shown[~ok], "x", color=BEFORE_COLOR, ms=6,
                    label=f"below threshold ({int((~ok).sum())}; zeros drawn at the bottom)")
    ax.axhline(thr, color=BEFORE_COLOR, ls="--", lw=1, label=f"rank threshold {rtol:g} x max")
    ax.set_xlabel("index")
    ax.set_ylabel("singular value (columns scaled to unit norm)")
    ax.set_title(title or f"identifiability: rank {rank} of {len(s)}", fontsize=10)
    ax.grid(which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    return _finish(fig, path, force)


# ----------------------------------------------------------------------------- parameters
def plot_parameter_comparison(names: Sequence[str], identified, true=None, std=None, *,
                              factors: Sequence[float] | None = None, units: Sequence[str] | None = None,
                              dropped: Sequence[int] = (), title: str | None = None, path=None,
                              force: bool = False) -> Figure:
    """Identified parameter errors (with +/- std bars) next to the true ones, one row per
    parameter, in display units (``factors`` multiply the SI values; ``units`` label them,
    e.g. from :func:`display_unit`); one panel per unit, each on its own scale.  A second
    column shows identified minus true in standard deviations when both are given.
    ``dropped`` (indices) are greyed: held at nominal.
    """
    ident = np.asarray(identified, float)
    n = len(ident)
    if len(names) != n:
        raise DataError(f"{len(names)} names for {n} parameters")
    if n == 0:
        raise DataError("no parameters to plot")
    f = np.ones(n) if factors is None else np.asarray(factors, float)
    tru = None if true is None else np.asarray(true, float)
    sd = None if std is None else np.asarray(std, float)
    units = list(units) if units is not None else [""] * n
    held = set(int(i) for i in dropped)
    groups: dict[str, list[int]] = {}
    for i, u in enumerate(units):
        groups.setdefault(u, []).append(i)
    two = tru is not None and sd is not None
    fig = _figure(11.0 if two else 7.5, max(3.0, 0.17 * n + 0.9 * len(groups) + 0.6))
    gs = fig.add_gridspec(len(groups), 2 if two else 1, height_ratios=[len(g) + 1.5 for g in groups.values()],
                          width_ratios=[2.2, 1] if two else [1])
    with np.errstate(invalid="ignore", divide="ignore"):
        z = (ident - tru) / sd if two else None
    for r, (unit, idx) in enumerate(groups.items()):
        ax = fig.add_subplot(gs[r, 0])
        m = len(idx)
        y = np.arange(m)[::-1]
        h = 0.38 if tru is not None else 0.7
        xerr = None if sd is None else np.nan_to_num(sd[idx] * f[idx])
        ax.barh(y + (h / 2 if tru is not None else 0), ident[idx] * f[idx], h, xerr=xerr, color=AFTER_COLOR,
                label="identified (+/- std)" if sd is not None else "identified",
                error_kw={"elinewidth": 0.8, "capsize": 1.5})
        if tru is not None:
            ax.barh(y - h / 2, tru[idx] * f[idx], h, color=TRUE_COLOR, label="true")
        ax.set_yticks(y)
        ax.set_yticklabels([names[i] + (" (held)" if i in held else "") for i in idx], fontsize=7)
        for t, i in zip(ax.get_yticklabels(), idx):
            if i in held:
                t.set_color("#999999")
        ax.axvline(0, color="#888888", lw=0.6)
        ax.set_ylim(-0.7, m - 0.3)
        ax.set_xlabel(f"parameter error ({unit})" if unit else "parameter error", fontsize=8)
        ax.grid(axis="x", alpha=0.3)
        ax.tick_params(axis="x", labelsize=7)
        if r == 0:
            ax.legend(fontsize=7, loc="best")
            ax.set_title(title or ("identified vs true parameter errors" if tru is not None
                                   else "identified parameter errors"), fontsize=10)
        if two:
            ax2 = fig.add_subplot(gs[r, 1], sharey=ax)
            assert z is not None   # two: truth and std given
            zz = np.where(np.isfinite(z[idx]), z[idx], 0.0)
            ax2.barh(y, zz, 0.7, color=np.where(np.abs(zz) > 3, BEFORE_COLOR, "#8c8c8c"))
            for v in (-3, 3):
                ax2.axvline(v, color=BEFORE_COLOR, ls="--", lw=0.8)
            ax2.axvline(0, color="#888888", lw=0.6)
            ax2.tick_params(axis="y", labelleft=False)
            ax2.tick_params(axis="x", labelsize=7)
            ax2.set_xlabel("(identified - true) / std", fontsize=8)
            ax2.grid(axis="x", alpha=0.3)
            if r == 0:
                ax2.set_title("deviation in standard deviations", fontsize=10)
    return _finish(fig, path, force)
