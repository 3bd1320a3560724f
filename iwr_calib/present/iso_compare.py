"""The ISO 9283 report's ``predicted`` section: the figures predicted before the test beside the measured ones.

ISO.json's ``predicted`` block (the plan's PLAN.json, :mod:`iwr_calib.jobs.iso_plan`) holds per
position the expected ``AP_p`` (mean of its distribution) and its 95 % quantile ``AP_p_95``, the
population ``RP_l``, and for the distance the expected magnitude of ``AD_p``, its 95 % quantile and
``RD_p``.  The section tabulates them against the measured figures (um, urad) and draws one chart:
per position a bar up to the predicted 95 % quantile of AP_p, a tick at its mean and a dot at the
measured value.  A measured AP_p above the 95 % quantile at more than one position in twenty says
the calibration's uncertainty is too optimistic (or the robot changed since).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.present import report_html as H

__all__ = ["predicted_section"]


def _um(x) -> str:
    return H.num(x, ".2f", 1e6)


def _inside(measured: float, q95: float) -> str:
    return "yes" if abs(measured) <= q95 else "no"


def _chart(res: dict, pred: dict):
    from matplotlib.figure import Figure

    from iwr_calib.present.plots import FigureCanvasAgg

    keys = [k for k in res["positions"] if k in pred["positions"]]
    fig = Figure(figsize=(1.1 * max(len(keys), 3) + 1.5, 3.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x = np.arange(len(keys))
    q95 = np.array([pred["positions"][k]["AP_p_95"] for k in keys]) * 1e6
    mean = np.array([pred["positions"][k]["AP_p"] for k in keys]) * 1e6
    meas = np.array([res["positions"][k]["AP_p"] for k in keys]) * 1e6
    ax.bar(x, q95, width=0.5, color="#c8d4f0", label="predicted 95 % quantile")
    ax.hlines(mean, x - 0.25, x + 0.25, color="#2040e0", lw=2, label="predicted mean")
    ax.scatter(x, meas, color="#d020d0", zorder=3, label="measured")
    ax.set_xticks(x, [f"P{k}" for k in keys])
    ax.set_ylabel("AP_p (um)")
    top = float(max(q95.max(initial=0.0), meas.max(initial=0.0)))
    ax.set_ylim(0.0, 1.35 * top if top > 0 else 1.0)              # room for the legend above the bars
    ax.legend(fontsize=7, loc="upper center", ncol=3)
    fig.tight_layout()
    return fig


def predicted_section(res: dict) -> str:
    """The section's HTML of an ISO.json ``res`` (``res["predicted"]`` may be None: a line that says how to
    get a prediction)."""
    pred = res.get("predicted")
    if not pred:
        return H.p("No prediction compared: iso9283 --plan --calibration CAL.json --repeatability SIGMA writes one "
                   "beside CMD.csv (<CMD stem>.json, read here automatically), or give --predicted PLAN.json.")
    a = pred.get("assumptions") or {}
    rows = []
    for k, f in res["positions"].items():
        g = pred["positions"].get(k)
        if g is None:
            continue
        rows.append((f"P{k}", _um(f["AP_p"]), _um(g["AP_p"]), _um(g["AP_p_95"]), _inside(f["AP_p"], g["AP_p_95"]),
                     _um(f["RP_l"]), _um(g["RP_l"])))
    out = H.p(f"Predicted by {pred['path']} before the test: repeatability "
              f"{H.num(a.get('repeatability_m'), '.3g', 1e6)} um per axis over {a.get('n_cycles', '-')} cycles, the "
              "calibration's uncertainty (the joint covariance of the predicted positions). AP_p is a random figure "
              "before the test: its mean and 95 % quantile are given; RP_l is the population value.")
    out += H.img(_chart(res, pred), "measured AP_p against its predicted distribution")
    out += H.table(("position", "AP_p measured (um)", "AP_p predicted mean (um)", "AP_p predicted 95 % (um)",
                    "within 95 %", "RP_l measured (um)", "RP_l predicted (um)"), rows)
    orient = [k for k, f in res["positions"].items() if "RP_a" in f and "RP_a" in pred["positions"].get(k, {})]
    if orient:
        orows = [(f"P{k}", *(H.num(res["positions"][k][f"RP_{c}"], ".2f", 1e6) for c in "abc"),
                  *(H.num(pred["positions"][k][f"RP_{c}"], ".2f", 1e6) for c in "abc")) for k in orient]
        out += H.table(("position", "RP_a measured (urad)", "RP_b", "RP_c", "RP_a predicted (urad)", "RP_b", "RP_c"),
                       orows)
    d, pd = res.get("distance"), pred.get("distance")
    if d is not None and pd is not None and pd.get("pair") == d["pair"]:
        drows = [("|AD_p| (um)", _um(abs(d["AD_p"])), f"{_um(pd['AD_p'])} (95 %: {_um(pd['AD_p_95'])})",
                  _inside(d["AD_p"], pd["AD_p_95"])),
                 ("RD_p (um)", _um(d["RD_p"]), _um(pd["RD_p"]), "-")]
        out += H.p(f"Distance P{d['pair'][0]} - P{d['pair'][1]}: AD_p is signed; its prediction is of its magnitude.")
        out += H.table(("figure", "measured", "predicted", "within 95 %"), drows, left=(0,))
    for n in pred.get("notes") or []:
        out += H.p(str(n))
    return out
