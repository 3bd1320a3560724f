"""Figures of a :class:`~iwr_calib.bayes.mcmc.Posterior`: traces, marginals, corner plot, correlations.

Every function returns a :class:`matplotlib.figure.Figure` drawn on the Agg canvas (no pyplot,
no display, nothing left in pyplot's figure registry) and, with ``path``, also writes it
atomically (PNG unless the suffix names another format Matplotlib knows).  Parameters are chosen
by name or index; values are plotted in the posterior's units (SI), optionally multiplied by
``scale`` (e.g. ``1e3`` for mm / mrad).  The corner plot mirrors the 2-D marginal plots that the
thesis (Figures 12-18) used to spot correlated parameter errors.
"""

from __future__ import annotations

import io as _bytes_io
import os
from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from numpy.typing import ArrayLike

from iwr_calib.errors import OutputError
from iwr_calib.files import atomic_write_bytes
from iwr_calib.bayes.mcmc import OptionError, Posterior
from iwr_calib.present.plots import _figure as _new_figure

__all__ = ["plot_corner", "plot_correlation_matrix", "plot_marginals", "plot_traces"]

Params = Sequence[str | int] | None


def save_figure(fig: Figure, path: str | os.PathLike[str] | None, dpi: int) -> None:
    """Write the figure to ``path`` atomically (format from the suffix, PNG by default; ``dpi`` dots per
    inch), overwriting it; ``None``: nothing.  OutputError when the directory does not exist."""
    if path is None:
        return
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise OutputError(f"{path}: directory {directory} does not exist")
    buf = _bytes_io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".").lower() or "png", dpi=dpi)
    atomic_write_bytes(path, buf.getvalue(), force=True)


def _select(post: Posterior, params: Params, max_params: int | None) -> list[int]:
    if params is None:
        idx = list(range(post.n_params))
        if max_params is not None:
            idx = idx[:max_params]
    else:
        idx = [post.index(p) for p in params]
        if not idx:
            raise OptionError("no parameters selected for plotting")
    return idx


def _scales(scale: float | ArrayLike, idx: list[int], d: int) -> np.ndarray:
    s = np.asarray(scale, dtype=float)
    s = np.full(d, float(s)) if s.ndim == 0 else s
    if s.shape != (d,):
        raise OptionError(f"scale must be a scalar or have {d} entries")
    return s[idx]


def plot_traces(
    post: Posterior,
    params: Params = None,
    *,
    max_params: int = 9,
    include_log_post: bool = True,
    scale: float | ArrayLike = 1.0,
    path: str | os.PathLike[str] | None = None,
    dpi: int = 120,
) -> Figure:
    """Trace of each selected parameter (all chains overlaid), plus the log posterior.

    ``params`` defaults to the first ``max_params`` parameters.
    """
    idx = _select(post, params, max_params)
    sc = _scales(scale, idx, post.n_params)
    rows = len(idx) + (1 if include_log_post else 0)
    fig = _new_figure(9.0, 1.6 * rows + 0.6)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    it = np.arange(post.n_draws)
    lw = 0.4 if post.n_draws > 2000 else 0.8
    for ax, i, s in zip(axes, idx, sc):
        for c in range(post.n_chains):
            ax.plot(it, post.samples[c, :, i] * s, lw=lw, alpha=0.8)
        ax.set_ylabel(post.names[i], fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_title(
            f"R-hat {post.rhat[i]:.3f}   ESS {post.ess[i]:.0f}", fontsize=7, loc="right", pad=2
        )
    if include_log_post:
        ax = axes[-1]
        for c in range(post.n_chains):
            ax.plot(it, post.log_post[c], lw=lw, alpha=0.8)
        ax.set_ylabel("log post", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel("draw (after burn-in)", fontsize=8)
    fig.suptitle(f"Traces ({post.n_chains} chains)", fontsize=10)
    save_figure(fig, path, dpi)
    return fig


def plot_marginals(
    post: Posterior,
    params: Params = None,
    *,
    max_params: int = 16,
    bins: int = 50,
    ncols: int = 4,
    prob: float = 0.95,
    truth: ArrayLike | None = None,
    scale: float | ArrayLike = 1.0,
    path: str | os.PathLike[str] | None = None,
    dpi: int = 120,
) -> Figure:
    """1-D marginal histograms with the mean (solid) and the ``prob`` credible interval (dashed).

    ``truth`` (``(d,)``, optional) is drawn as a red line, e.g. the simulated true errors.
    """
    idx = _select(post, params, max_params)
    sc = _scales(scale, idx, post.n_params)
    if ncols < 1:
        raise OptionError("ncols must be >= 1")
    tr = None if truth is None else np.asarray(truth, dtype=float).ravel()
    if tr is not None and tr.shape != (post.n_params,):
        raise OptionError(f"truth must have {post.n_params} entries")
    ncols = min(ncols, len(idx))
    nrows = -(-len(idx) // ncols)
    fig = _new_figure(2.6 * ncols, 2.1 * nrows + 0.4)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    iv = post.interval(prob)
    for k, ax in enumerate(axes):
        if k >= len(idx):
            ax.set_visible(False)
            continue
        i, s = idx[k], sc[k]
        ax.hist(post.flat[:, i] * s, bins=bins, density=True, color="C0", alpha=0.75)
        ax.axvline(post.mean[i] * s, color="k", lw=1.0)
        for v in iv[i]:
            ax.axvline(v * s, color="k", lw=0.8, ls="--")
        if tr is not None:
            ax.axvline(tr[i] * s, color="C3", lw=1.0)
        ax.set_title(post.names[i], fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_yticks([])
    fig.suptitle(f"Marginal posteriors (mean, {prob:.0%} interval)", fontsize=10)
    save_figure(fig, path, dpi)
    return fig


def plot_corner(
    post: Posterior,
    params: Params = None,
    *,
    max_params: int = 6,
    kind: str = "hexbin",
    max_points: int = 20000,
    bins: int = 40,
    truth: ArrayLike | None = None,
    scale: float | ArrayLike = 1.0,
    path: str | os.PathLike[str] | None = None,
    dpi: int = 120,
) -> Figure:
    """Corner plot: 2-D marginals below the diagonal, 1-D marginals on it.

    ``kind`` is ``"hexbin"`` (density) or ``"scatter"`` (at most ``max_points`` evenly thinned
    draws).  Each 2-D panel is labelled with the posterior correlation ``rho``.
    """
    if kind not in ("hexbin", "scatter"):
        raise OptionError(f"kind must be 'hexbin' or 'scatter', got {kind!r}")
    idx = _select(post, params, max_params)
    sc = _scales(scale, idx, post.n_params)
    tr = None if truth is None else np.asarray(truth, dtype=float).ravel()
    if tr is not None and tr.shape != (post.n_params,):
        raise OptionError(f"truth must have {post.n_params} entries")
    n = len(idx)
    flat = post.flat
    step = max(1, flat.shape[0] // max(max_points, 1))
    thin = flat[::step]
    corr = post.correlation
    size = max(1.7 * n, 3.0)
    fig = _new_figure(size, size)
    axes = fig.subplots(n, n, squeeze=False)
    for r in range(n):
        for c in range(n):
            ax = axes[r, c]
            i, j = idx[r], idx[c]
            if c > r:
                ax.set_visible(False)
                continue
            ax.tick_params(labelsize=6)
            if r == c:
                ax.hist(flat[:, i] * sc[r], bins=bins, density=True, color="C0", alpha=0.75)
                ax.set_yticks([])
                if tr is not None:
                    ax.axvline(tr[i] * sc[r], color="C3", lw=1.0)
            else:
                xv, yv = flat[:, j] * sc[c], flat[:, i] * sc[r]
                if kind == "hexbin":
                    ax.hexbin(xv, yv, gridsize=bins // 2 or 1, cmap="Blues", mincnt=1, linewidths=0.0)
                else:
                    ax.plot(thin[:, j] * sc[c], thin[:, i] * sc[r], ".", ms=1.0, alpha=0.3, color="C0")
                if tr is not None:
                    ax.plot(tr[j] * sc[c], tr[i] * sc[r], "+", color="C3", ms=8)
                ax.text(
                    0.04, 0.92, f"rho={corr[i, j]:+.2f}", transform=ax.transAxes, fontsize=6,
                    va="top", color="C3" if abs(corr[i, j]) > 0.9 else "k",
                )
            if r == n - 1:
                ax.set_xlabel(post.names[j], fontsize=7)
            else:
                ax.set_xticklabels([])
            if c == 0 and r > 0:
                ax.set_ylabel(post.names[i], fontsize=7)
            elif c > 0:
                ax.set_yticklabels([])
    fig.suptitle("2-D marginal posteriors", fontsize=10)
    save_figure(fig, path, dpi)
    return fig


def plot_correlation_matrix(
    corr: Posterior | ArrayLike,
    names: Sequence[str] | None = None,
    *,
    annotate: bool | None = None,
    groups: Sequence[Sequence[str]] | None = None,
    path: str | os.PathLike[str] | None = None,
    dpi: int = 120,
) -> Figure:
    """Heatmap of a correlation matrix (``Posterior`` or ``(n, n)`` array) on ``[-1, 1]``.

    ``annotate`` writes the values in the cells (default: when ``n <= 16``).  ``groups`` (e.g.
    ``CorrelationAnalysis.groups``) are outlined when their members are contiguous, and their
    labels are coloured otherwise.
    """
    if isinstance(corr, Posterior):
        nm = list(corr.names) if names is None else [str(s) for s in names]
        C = corr.correlation
    else:
        C = np.asarray(corr, dtype=float)
        nm = [f"theta{i}" for i in range(C.shape[0])] if names is None else [str(s) for s in names]
    if C.ndim != 2 or C.shape[0] != C.shape[1] or len(nm) != C.shape[0]:
        raise OptionError(f"correlation matrix {C.shape} does not match {len(nm)} names")
    n = C.shape[0]
    annotate = n <= 16 if annotate is None else annotate
    side = min(max(4.0, 0.32 * n + 2.0), 16.0)
    fig = _new_figure(side + 1.0, side)
    ax = fig.subplots()
    im = ax.imshow(C, cmap="RdBu_r", vmin=-1.0, vmax=1.0, interpolation="nearest")
    fs = max(4, min(8, int(160 / max(n, 1))))
    ax.set_xticks(range(n), nm, rotation=90, fontsize=fs)
    ax.set_yticks(range(n), nm, fontsize=fs)
    if annotate:
        for a in range(n):
            for b in range(n):
                ax.text(b, a, f"{C[a, b]:.2f}", ha="center", va="center", fontsize=fs - 1,
                        color="w" if abs(C[a, b]) > 0.6 else "k")
    if groups:
        colours = [f"C{k % 10}" for k in range(len(groups))]
        for g, col in zip(groups, colours):
            members = sorted(nm.index(x) for x in g if x in nm)
            if not members:
                continue
            if members == list(range(members[0], members[-1] + 1)):
                lo, hi = members[0] - 0.5, members[-1] + 0.5
                ax.add_patch(Rectangle((lo, lo), hi - lo, hi - lo, fill=False, ec=col, lw=2.0))
            for k in members:
                ax.get_xticklabels()[k].set_color(col)
                ax.get_yticklabels()[k].set_color(col)
    fig.colorbar(im, ax=ax, shrink=0.8, label="correlation")
    ax.set_title("Posterior correlation matrix", fontsize=10)
    save_figure(fig, path, dpi)
    return fig
