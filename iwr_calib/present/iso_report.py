"""The ISO 9283 report page (``iwr-calib iso9283 ... --report``): one self-contained HTML file.

Sections (``id`` of each ``<section>``, :data:`ISO_SECTIONS`): ``summary`` (files, cycles, units,
the orientation convention), ``positions`` (the five test positions, commanded, in 3-D with the
mean error of each magnified, and their table), ``figures`` (AP_p, AP_x/y/z, RP_l per position,
AP_a/b/c and RP_a/b/c when orientations were measured), ``predicted`` (the figures predicted before
the test beside the measured ones, :mod:`iwr_calib.present.iso_compare`), ``scatter`` (each position's attained
points about their mean in the x-y and x-z planes, with the RP_l circle and the direction of the
commanded position), ``distance`` and ``notes``.  Figures in micrometres (and microradians);
ISO.json holds the same numbers in SI.  Matplotlib figures are embedded as base64 PNG: the page
opens offline.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from iwr_calib.version import __version__
from iwr_calib.present import report_html as H
from iwr_calib.present.iso_compare import predicted_section

__all__ = ["iso_report_html", "write_iso_report", "ISO_SECTIONS"]

ISO_SECTIONS = ("summary", "positions", "figures", "predicted", "scatter", "distance", "notes")


def _um(x) -> str:
    return H.num(x, ".2f", 1e6)


def _summary(res: dict, run) -> str:
    meas = run.measured
    rows = [("measured", res["measured"]["path"]), ("commanded", res["commanded"]["path"]),
            ("predicted", res["predicted"]["path"] if res.get("predicted") else "none"),
            ("positions", ", ".join(res["positions"])),
            ("cycles", int(len(np.unique(meas.cycle))) if meas is not None else "-"),
            ("orientation figures", "yes" if res["orientation"] else "no (positions only)"),
            ("units", "this page: um and urad; ISO.json: m and rad")]
    if res["orientation"]:
        rows.append(("orientation convention", res["orientation_convention"]))
    return H.table(("item", "value"), rows, left=(0, 1))


def _positions_figure(res: dict):
    from matplotlib.figure import Figure

    from iwr_calib.present.plots import FigureCanvasAgg

    fig = Figure(figsize=(6.0, 5.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    P = {k: np.array(v["commanded"]) for k, v in res["positions"].items()}
    E = {k: np.array(v["mean"]) - np.array(v["commanded"]) for k, v in res["positions"].items()}
    pts = np.array(list(P.values()))
    span = float(np.ptp(pts, axis=0).max()) if len(pts) > 1 else 1.0
    top = max((float(np.linalg.norm(e)) for e in E.values()), default=0.0)
    scale = 0.15 * span / top if top > 0 else 1.0
    ring = [k for k in ("2", "3", "4", "5") if k in P]
    if len(ring) == 4:
        loop = np.array([P[k] for k in ring + ring[:1]])
        ax.plot(loop[:, 0], loop[:, 1], loop[:, 2], color="#99a", lw=1)
    for k, p in P.items():
        ax.scatter(*p, color="#2040e0", s=20)
        ax.text(*p, f" P{k}", fontsize=9)
        e = p + scale * E[k]
        ax.plot([p[0], e[0]], [p[1], e[1]], [p[2], e[2]], color="#d020d0", lw=2)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"commanded positions; mean errors x{scale:.3g} (magenta)", fontsize=10)
    return fig


def _positions(res: dict) -> str:
    out = H.img(_positions_figure(res), "the test positions in 3-D")
    rows = [(f"P{k}", *(f"{c:.6f}" for c in v["commanded"]), *(f"{c:.6f}" for c in v["mean"]))
            for k, v in res["positions"].items()]
    return out + H.table(("position", "x_c (m)", "y_c (m)", "z_c (m)", "mean x (m)", "mean y (m)", "mean z (m)"), rows)


def _figures(res: dict) -> str:
    keys = ["AP_p", "AP_x", "AP_y", "AP_z", "RP_l"]
    heads = ["position", "cycles"] + [f"{k} (um)" for k in keys]
    if res["orientation"]:
        okeys = ["AP_a", "AP_b", "AP_c", "RP_a", "RP_b", "RP_c"]
        heads += [f"{k} (urad)" for k in okeys]
    else:
        okeys = []
    rows = [[f"P{k}", v["n_cycles"]] + [_um(v[c]) for c in keys] + [_um(v[c]) for c in okeys]
            for k, v in res["positions"].items()]
    return (H.p("AP_p = |mean attained - commanded|, AP_x/y/z its components; RP_l = mean(l_j) + 3 S_l, l_j = |p_j - "
                "mean|, S_l the sample standard deviation (n - 1).") + H.table(heads, rows))


def _scatter_figure(res: dict, run):
    from matplotlib.figure import Figure

    from iwr_calib.present.plots import FigureCanvasAgg

    meas = run.measured
    keys = list(res["positions"])
    fig = Figure(figsize=(2.6 * max(len(keys), 1), 5.4))
    FigureCanvasAgg(fig)
    t = np.linspace(0, 2 * np.pi, 200)
    for j, k in enumerate(keys):
        f = res["positions"][k]
        p = meas.p[meas.position == int(k)]
        d = (p - np.array(f["mean"])) * 1e6
        ap = -np.array([f["AP_x"], f["AP_y"], f["AP_z"]]) * 1e6       # commanded, seen from the mean
        r = f["RP_l"] * 1e6
        for row, (a, b, name) in enumerate(((0, 1, "y"), (0, 2, "z"))):
            ax = fig.add_subplot(2, len(keys), row * len(keys) + j + 1)
            ax.scatter(d[:, a], d[:, b], s=8, color="#2040e0")
            ax.plot(r * np.cos(t), r * np.sin(t), color="#888", lw=1)
            lim = 1.15 * max(r, float(np.abs(d[:, [a, b]]).max(initial=0.0)), 1e-3)
            v = ap[[a, b]]
            n = float(np.linalg.norm(v))
            if n > 0:
                tip = v if n <= lim else v * (0.9 * lim / n)
                ax.annotate("", xy=tuple(tip), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "#d020d0"})
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
            ax.set_xlabel("x (um)", fontsize=8)
            ax.set_ylabel(f"{name} (um)", fontsize=8)
            if row == 0:
                ax.set_title(f"P{k}: AP_p {f['AP_p'] * 1e6:.1f} um\nRP_l {r:.1f} um", fontsize=8)
    fig.tight_layout()
    return fig


def _scatter(res: dict, run) -> str:
    out = H.img(_scatter_figure(res, run), "attained positions about their mean, per position")
    return (H.p("Attained positions about their mean (um), projected on x-y (top) and x-z (bottom); the circle has "
                "the radius RP_l; the magenta arrow points to the commanded position (shortened to the frame when it "
                "is further than the scatter).") + out)


def _distance(res: dict) -> str:
    d = res["distance"]
    if d is None:
        return H.p("No distance characteristics (see the notes).")
    a, b = d["pair"]
    rows = [("pair", f"P{a} - P{b}"), ("cycles", d["n_cycles"]), ("D_c (m)", f"{d['D_c']:.6f}"),
            ("mean D (m)", f"{d['D_mean']:.6f}"), ("AD_p (um)", _um(d["AD_p"])), ("RD_p (um)", _um(d["RD_p"])),
            ("AD_x, AD_y, AD_z (um)", ", ".join(_um(d[k]) for k in ("AD_x", "AD_y", "AD_z"))),
            ("RD_x, RD_y, RD_z (um)", ", ".join(_um(d[k]) for k in ("RD_x", "RD_y", "RD_z")))]
    return (H.p("D_j = |p_A,j - p_B,j| over the cycles that attained both; AD_p = mean(D_j) - D_c, RD_p = 3 S_D.")
            + H.table(("item", "value"), rows, left=(0, 1)))


def iso_report_html(run) -> str:
    """The report page (HTML text) of an :class:`~iwr_calib.jobs.iso9283.IsoRun`."""
    res = run.result
    parts = [f"<h1>{H.esc('ISO 9283 pose and distance characteristics')}</h1>",
             H.p(f"{Path(res['measured']['path']).name} against {Path(res['commanded']['path']).name}; report by "
                 f"iwr-calib {__version__}, {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}."),
             "<nav>" + "".join(f'<a href="#{s}">{s}</a>' for s in ISO_SECTIONS) + "</nav>",
             H.section("summary", "Summary", _summary(res, run)),
             H.section("positions", "Test positions", _positions(res)),
             H.section("figures", "Pose accuracy and repeatability", _figures(res)),
             H.section("predicted", "Predicted and measured", predicted_section(res)),
             H.section("scatter", "Scatter per position", _scatter(res, run)),
             H.section("distance", "Distance accuracy and repeatability", _distance(res)),
             H.section("notes", "Notes", "<ul>" + "".join(f"<li>{H.esc(n)}</li>" for n in res["notes"]) + "</ul>"
                       if res["notes"] else H.p("None."))]
    return H.document(f"iwr-calib iso9283: {Path(res['measured']['path']).name}", parts)


def write_iso_report(run, path, *, force: bool = False, inputs=()) -> Path:
    """Write :func:`iso_report_html` to ``path`` (atomically; never over an input, over a file only with ``force``)."""
    from iwr_calib.files import atomic_write_text

    return atomic_write_text(path, iso_report_html(run), force=force, inputs=inputs)
