"""The sections of the calibration report, each an HTML fragment (see :mod:`iwr_calib.present.report`).

The shared sections of every family's report: the rows of a summary that every family has
(``fit_rows``, ``base_rows``, ``chi2_note``; the rest of it is the family's), ``ba_table``
(before/after, thesis Table 9 layout), ``pose_error_plots`` and ``pose_table`` (per pose, each
linked to the pose numbers of the data file), ``target_table`` (per measured target),
``parameters``, ``identifiability``, ``outliers`` (per seen target), ``convergence``,
``posterior`` and ``provenance``.  SI inside, mm and degrees here.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from iwr_calib.version import __version__
from iwr_calib.errors import UserError
from iwr_calib.files import file_sha256
from iwr_calib.present import report_html as H

def chain_path(cal_path: Path):
    for cand in (cal_path.with_suffix(".chain.npz"), Path(str(cal_path) + ".chain.npz")):
        if cand.is_file():
            return cand
    return None


# ----------------------------------------------------------------------------- sections
def fit_rows(fit: dict) -> list[tuple[str, str]]:
    """Fit statistics of CAL.json's ``fit`` (both families): residual counts, chi2, residuals in mm/deg, time."""
    rows = [("residuals", f"{fit.get('n_residuals')} (dof {fit.get('dof')})"),
            ("chi2 / reduced chi2", f"{H.num(fit.get('chi2'), '.6g')} / {H.num(fit.get('reduced_chi2'), '.4g')}"),
            ("rms of normalised residuals", H.num(fit.get("rms_weighted"), ".4g"))]
    if "legs_rms_m" in fit:
        rows.append(("leg residuals", f"rms {H.mm(fit['legs_rms_m'])} mm, max {H.mm(fit.get('legs_max_m'))} mm"))
    if "pos_rms_m" in fit:
        rows.append(("position residuals", f"rms {H.mm(fit['pos_rms_m'])} mm"
                     + (f", max {H.mm(fit['pos_max_m'])} mm" if "pos_max_m" in fit else "")))
    if "rot_rms_rad" in fit:
        rows.append(("orientation residuals", f"rms {H.deg(fit['rot_rms_rad'])} deg"
                     + (f", max {H.deg(fit['rot_max_rad'])} deg" if "rot_max_rad" in fit else "")))
    if "function_evaluations" in fit:
        rows.append(("function evaluations", str(fit["function_evaluations"])))
    rows.append(("fit time", f"{H.num(fit.get('seconds'), '.3f')} s"))
    return rows


def base_rows(d: dict, label: str, registered: str) -> list[tuple[str, str]]:
    """The calibrated base pose (``base`` {xyz, quat}) in mm and degrees, or no row."""
    base = d.get("base") or {}
    if not base:
        return []
    from iwr_calib.model import se3

    ang = np.linalg.norm(se3.log3(se3.quat_to_matrix(np.array(base["quat"], float))))
    return [(label, f"xyz {', '.join(H.mm(v) for v in base['xyz'])} mm, rotation {math.degrees(ang):.5f} deg"
             + (f" ({registered})" if (d.get("fit") or {}).get("registered_base") else ""))]


def chi2_note(fit: dict) -> str:
    """A warning when the reduced chi2 says the residuals exceed the stated noise."""
    if fit.get("reduced_chi2") is not None and fit["reduced_chi2"] > 4:
        return H.p(f"The reduced chi2 is {fit['reduced_chi2']:.3g}: the residuals are larger than the stated "
                   "noise (model errors the model cannot express, or the noise is understated).", "note warn")
    return ""


def ba_table(ba: dict, family: str = "hybrid") -> str:
    """The before/after table (thesis Table 9 layout) of the rows that apply to ``family``."""
    from iwr_calib.present.tables import before_after_rows

    out = []
    for label, key, unit in before_after_rows(ba, family):
        fmt = H.mm if unit == "m" else H.deg
        b = (ba.get("before") or {}).get(key)
        a = (ba.get("after") or {}).get(key)
        ratio = f"{b / a:.3g}x" if b is not None and a not in (None, 0) else "-"
        out.append((label, fmt(b), fmt(a), ratio))
    return H.table(("errors type", "before calibration", "after calibration", "improvement"), out)


def pose_error_plots(before: dict, after: dict, labels, has_pose: bool, what: str,
                     href: str = "#pose-{}", legs: bool | None = None) -> str:
    """Per-pose bar charts (position, orientation, legs) and histograms; every bar group of the
    per-pose charts links to ``href.format(pose number)`` (the 3-D view at that pose, or its row
    of :func:`pose_table`).  ``legs`` (default: ``has_pose``) draws the leg chart (the IWR's)."""
    legs = has_pose if legs is None else legs
    from iwr_calib.present.plots import plot_error_histograms, plot_pose_errors

    def chart(quantity: str, alt: str) -> str:
        fig = plot_pose_errors(before, after, quantity=quantity, labels=labels)
        return H.pose_linked_img(fig, alt, labels, href)

    parts = [f"<h3>Position errors per pose ({H.esc(what)})</h3>", chart("position", "position errors per pose")]
    if has_pose:
        parts += [f"<h3>Orientation errors per pose ({H.esc(what)})</h3>",
                  chart("orientation", "orientation errors per pose")]
    if legs:
        parts += [f"<h3>Leg errors per pose ({H.esc(what)})</h3>",
                  H.p("Leg length predicted from the measured tool pose (inverse kinematics) minus the leg reading."),
                  chart("legs", "leg errors per pose")]
    parts += ["<h3>Histograms</h3>", H.img(plot_error_histograms(before, after), "error histograms")]
    return "\n".join(parts)


def pose_table(numbers, before: dict, after: dict, has_pose: bool, view_href: str | None) -> str:
    """One row per pose (``id="pose-N"``, N its number in the data file): position and orientation
    errors before/after (mm, deg), and a link to the 3-D view at that pose when ``view_href``
    (e.g. ``view.html#pose={}``) is given."""
    heads = ["pose", "position before (mm)", "position after (mm)"]
    if has_pose:
        heads += ["orientation before (deg)", "orientation after (deg)"]
    rows = []
    for i, n in enumerate(numbers):
        cell = H.esc(n) if view_href is None else \
            f'<a href="{H.esc(view_href.format(n))}" title="the 3-D view at pose {n}">{n}</a>'
        row = [cell, H.mm(before["position"][i]), H.mm(after["position"][i])]
        if has_pose:
            row += [H.deg(before["rotation"][i]), H.deg(after["rotation"][i])]
        rows.append(row)
    return H.table(heads, rows, row_ids=[f"pose-{n}" for n in numbers], raw_cols=(0,))


def target_table(targets) -> str:
    """Errors per measured target (:class:`~iwr_calib.present.animation.Target`, m in M):
    poses where it was seen, rms and max distance predicted - measured before/after (mm)."""
    rows = []
    for t in targets:
        M = np.asarray(t.measured, float)
        seen = np.all(np.isfinite(M), axis=1)
        row = [t.name, f"{int(seen.sum())} of {len(M)}"]
        for pred in (t.before, t.after):
            e = np.full(len(M), np.nan) if pred is None else np.linalg.norm(np.asarray(pred, float) - M, axis=1)
            e = e[np.isfinite(e)]
            row += [H.mm(np.sqrt(np.mean(e ** 2))) if e.size else "-", H.mm(e.max()) if e.size else "-"]
        rows.append(row)
    return H.table(("target", "poses seen", "rms before (mm)", "max before (mm)", "rms after (mm)",
                    "max after (mm)"), rows, left=(0, 1))


def truth_values(truth: dict | None, d: dict):
    """True values (SI) per parameter of the calibration, or None."""
    if not truth:
        return None, ""
    if truth.get("model") not in (None, d.get("model")):
        return None, (f"The truth is given in model {truth.get('model')!r}, the calibration in "
                      f"{d.get('model')!r}: parameters are not comparable one by one.")
    by_name = {p.get("name"): p for p in truth.get("parameters", []) if isinstance(p, dict)}
    vals: list[float] = []
    equivalent = False
    for p in d.get("parameters", []):
        t = by_name.get(p.get("name"))
        if t is None:
            vals.append(np.nan)
            continue
        if t.get("equivalent") is not None:
            equivalent = True
            vals.append(float(t["equivalent"]))
        else:
            vals.append(float(t["value"]) if t.get("value") is not None else np.nan)
    values = np.array(vals, float)
    if not np.any(np.isfinite(values)):
        return None, "The truth names none of the calibration's parameters."
    note = ("True values are shown moved along the unidentifiable directions so that the parameters held at "
            "nominal are zero: what an exact calibration would find." if equivalent else
            "True values as simulated; parameters in an unidentifiable combination with a held one absorb its "
            "true value, so they differ from it by design.")
    if (d.get("fit") or {}).get("registered_base") and d.get("model") != "full":
        note += (" The calibration registered the base frame first; its parameters are relative to the registered "
                 "frame, so the comparison is indicative only.")
    return values, note


def parameters(d: dict, truth: dict | None, kinds) -> str:
    from iwr_calib.calibrate.parameters import Parameter
    from iwr_calib.present.plots import display_unit, plot_parameter_comparison

    params = d.get("parameters") or []
    true, note = truth_values(truth, d)
    rows, classes, names, ident_v, std_v, factors, units, dropped = [], [], [], [], [], [], [], []
    for j, p in enumerate(params):
        f, unit = display_unit(p, kinds)
        try:
            descr = Parameter.from_dict(p).describe()
        except (KeyError, ValueError, IndexError):
            descr = p.get("name", "")
        v, s = p.get("value"), p.get("std")
        row = [p.get("name"), descr, unit, H.num(v, ".5f", f), H.num(s, ".5f", f)]
        if true is not None:
            t = true[j]
            z = (v - t) / s if (v is not None and s and np.isfinite(t)) else None
            row += [H.num(t, ".5f", f), H.num(None if not np.isfinite(t) else v - t, ".5f", f), H.num(z, ".2f")]
            bad = z is not None and abs(z) > 4
            classes.append("held" if not p.get("identifiable", True) else ("bad" if bad else ""))
        else:
            classes.append("held" if not p.get("identifiable", True) else "")
        row.append("yes" if p.get("identifiable", True) else "no (held at nominal)")
        rows.append(row)
        names.append(p.get("name"))
        ident_v.append(np.nan if v is None else v)
        std_v.append(np.nan if s is None else s)
        factors.append(f)
        units.append(unit)
        if not p.get("identifiable", True):
            dropped.append(j)
    heads = ["parameter", "meaning", "unit", "identified error", "std"]
    if true is not None:
        heads += ["true error", "identified - true", "(id. - true)/std"]
    heads.append("identifiable")
    parts = [H.p("Errors relative to the nominal robot, in mm, mdeg and units of 1e-3 (unitless POE twist "
                "components); the calibration file holds them in SI (m, rad). Standard deviations from the "
                "linearised covariance at the optimum, scaled by the reduced chi2.")]
    if note:
        parts.append(H.p(note))
    parts.append(H.table(heads, rows, left=(0, 1, 2, len(heads) - 1), row_classes=classes))
    fig = plot_parameter_comparison(names, ident_v, true, std_v if true is not None else std_v, factors=factors,
                                    units=units, dropped=dropped)
    parts.append(H.img(fig, "identified parameter errors"))
    return "\n".join(parts)


def identifiability(d: dict) -> str:
    from iwr_calib.present.plots import plot_singular_values

    ident = d.get("identifiability") or {}
    obs = ident.get("observability") or {}
    rows = [("rank", f"{ident.get('rank')} of {ident.get('n_parameters')} parameters"),
            ("condition number (identifiable columns, scaled)", H.num(ident.get("condition_number"), ".4g"))]
    meaning = {"O1": "geometric mean of the singular values / sqrt(m) (Borm & Menq)", "O2": "1 / condition number",
               "O3": "smallest singular value", "O4": "sigma_min^2 / sigma_max (noise amplification)",
               "O5": "1 / sum(1 / sigma_i)"}
    for k in ("O1", "O2", "O3", "O4", "O5"):
        if k in obs:
            rows.append((f"{k}: {meaning[k]}", H.num(obs[k], ".4g")))
    parts = [H.table(("quantity", "value"), rows)]
    sv = ident.get("singular_values")
    if sv:
        rtol = float(ident.get("rtol", 1e-8))
        parts.append(H.img(plot_singular_values(sv, rtol=rtol, rank=ident.get("rank")), "singular values"))
    un = d.get("unidentifiable") or []
    if un:
        parts.append(f"<h3>{len(un)} unidentifiable direction(s), each held at nominal</h3>")
        parts.append('<ul class="dirs">' + "".join(f"<li>{H.esc(s)}</li>" for s in un) + "</ul>")
    else:
        parts.append(H.p("All parameters are identifiable from these data."))
    return "\n".join(parts)


def outliers(d: dict) -> str:
    """Rows excluded from the fit, their scores and residuals (per seen target: mm, and deg for frames)."""
    outs = d.get("outliers") or []
    if not outs:
        return H.p("No pose was rejected as an outlier.")
    kinds = {t.get("kind") for t in d.get("targets") or []}
    per = 6 if kinds == {"frame"} else 3 if kinds == {"point"} else 0
    rows = []
    for o in outs:
        r = np.array(o.get("residuals") or [], float)
        if per and len(r) % per == 0:
            groups = r.reshape(-1, per)
            res = "; ".join(", ".join(f"{v * 1e3:.4f}" for v in g[:3]) + " mm"
                            + ("" if per == 3 else " / " + ", ".join(f"{np.degrees(v):.5f}" for v in g[3:]) + " deg")
                            for g in groups)
        else:
            res = ", ".join(f"{v:.4g}" for v in r) + f" ({o.get('units', 'SI')})"
        rows.append((o.get("row"), H.num(o.get("score"), ".1f"), res))
    return (H.p("Data rows (1-based, the header not counted) excluded from the fit; score = largest residual in "
                "robust standard deviations; residuals predicted - measured per seen target.")
            + H.table(("data row", "score", "residuals"), rows, left=(2,)))


def convergence(d: dict) -> str:
    from iwr_calib.present.plots import plot_convergence

    hist = d.get("history") or []
    if not hist:
        return H.p(f"No differential-evolution history (method {d.get('method')}).")
    last = hist[-1] if isinstance(hist[-1], dict) else {}
    text = f"{len(hist)} generations"
    if "seconds" in last:
        text += f" in {last['seconds']:.1f} s"
    return H.p(text + ".") + H.img(plot_convergence(hist), "DE convergence")


def posterior(d: dict, cal_path: Path, kinds=None) -> tuple[str, list]:
    post = d.get("posterior")
    inputs: list = []
    if not post:
        return H.p("No posterior (the calibration was not sampled with MCMC)."), inputs
    parts = []
    rows = None
    if isinstance(post, dict) and isinstance(post.get("summary"), list):
        rows = post["summary"]
    elif isinstance(post, dict) and isinstance(post.get("names"), list) and "mean" in post:
        rows = [{"name": n, "mean": post["mean"][i], "std": post.get("std", [None] * len(post["names"]))[i],
                 "ess": (post.get("ess") or [None] * len(post["names"]))[i],
                 "rhat": (post.get("rhat") or [None] * len(post["names"]))[i]} for i, n in enumerate(post["names"])]
    if rows:
        by_name = {p.get("name"): p for p in d.get("parameters") or []}
        from iwr_calib.present.plots import display_unit

        trows = []
        for r in rows:
            f, unit = display_unit(by_name[r["name"]], kinds) if r.get("name") in by_name else (1.0, "SI")
            trows.append((r.get("name"), unit, H.num(r.get("mean"), ".5f", f), H.num(r.get("std"), ".5f", f),
                          H.num(r.get("lo"), ".5f", f), H.num(r.get("hi"), ".5f", f), H.num(r.get("ess"), ".0f"),
                          H.num(r.get("rhat"), ".4f")))
        diag = post.get("diagnostics") or {}
        if diag:
            parts.append(H.p(f"max R-hat {H.num(diag.get('max_rhat'), '.4f')}, "
                            f"min ESS {H.num(diag.get('min_ess'), '.0f')}, "
                            f"mean acceptance {H.num(diag.get('acceptance_rate_mean'), '.3f')}; converged: "
                            f"{diag.get('converged')}"))
        parts.append(H.table(("parameter", "unit", "mean", "std", "2.5%", "97.5%", "ESS", "R-hat"), trows, left=(0, 1)))
    else:
        parts.append("<pre>" + H.esc(json.dumps(post, indent=1)[:20000]) + "</pre>")
    chain = chain_path(cal_path)
    if chain is None:
        parts.append(H.p(f"No chain file ({cal_path.with_suffix('.chain.npz').name}) next to the calibration: "
                        "no trace or corner plots."))
        return "\n".join(parts), inputs
    inputs.append(chain)
    try:
        from iwr_calib.bayes.mcmc import Posterior
        from iwr_calib.present.mcmc_plots import plot_corner, plot_traces
    except ImportError as err:
        parts.append(H.p(f"Trace and corner plots unavailable ({err}).", "note warn"))
        return "\n".join(parts), inputs
    try:
        p = Posterior.load(chain)
        parts.append(f"<h3>Traces ({H.esc(chain.name)})</h3>")
        parts.append(H.img(plot_traces(p, max_params=6, scale=1e3), "MCMC traces"))
        parts.append("<h3>Corner plot</h3>")
        parts.append(H.img(plot_corner(p, max_params=6, scale=1e3), "MCMC corner plot"))
        parts.append(H.p("Values x 1e3 (mm, mrad or 1e-3)."))
    except (UserError, ValueError, OSError) as err:
        parts.append(H.p(f"Could not plot the chain {chain.name}: {err}", "note warn"))
    return "\n".join(parts), inputs


def provenance(d: dict, cal_path: Path, data_path, data_sha, ident_path) -> str:
    prov = dict(d.get("provenance") or {})
    rows = []
    src = prov.pop("source", None)
    sha = prov.pop("sha256", None)
    rows.append(("identification data", f"{Path(src).name if src else '(in memory)'}"
                 + (f" (found: {ident_path})" if ident_path else "")))
    rows.append(("identification data sha256", sha or "-"))
    for k in ("seed", "created", "command"):
        if k in prov:
            rows.append((k, prov.pop(k)))
    for k in ("iwr_calib", "pinocchio", "numpy", "scipy", "python"):
        if k in prov:
            rows.append((f"version: {k}", prov.pop(k)))
    for k, v in prov.items():
        rows.append((k, json.dumps(v) if isinstance(v, (dict, list)) else v))
    rows.append(("calibration file", f"{cal_path.name}"))
    rows.append(("calibration file sha256", file_sha256(cal_path)))
    if data_path is not None:
        rows.append(("validation data", Path(data_path).name))
        rows.append(("validation data sha256", data_sha))
    rows.append(("report created", time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
                 + f" by iwr-calib {__version__}"))
    return H.table(("item", "value"), rows, left=(0, 1))

