"""``iwr-calib report``: a standalone HTML report of a calibration (CAL.json).

:func:`write_report` writes ``OUT/report.html`` (one file; figures embedded as base64 PNGs, CSS
inline, no script, no external URL: it opens offline) and ``OUT/view.html`` (the meshcat scene
of :mod:`iwr_calib.present.view`, offline too), shown in the report through ``<iframe src="view.html">``.

Sections (``id`` of each ``<section>``): ``summary`` (robot, model, method, objective, poses
used, fit statistics), ``validation`` (before/after table in the layout of thesis Table 9, mm
and degrees, on the ``data`` given; without ``data``, on the identification data when the file
named in the provenance is still there with the same SHA-256, labelled as a fit, not a
validation), ``pose-errors`` (per-pose bar charts and histograms), ``parameters`` (identified
errors and standard deviations in mm / mdeg, against the truth when one is given),
``identifiability`` (rank, condition number, O1..O5, singular values, unidentifiable directions
in words), ``outliers``, ``convergence`` (differential evolution, when used), ``posterior``
(MCMC summary and, when ``<CAL>.chain.npz`` exists, trace and corner plots), ``view`` and
``provenance`` (data file and SHA-256, versions, seed, creation time).

"Before" is the nominal robot of the calibration (``robot_config``) with its base frame
registered to the data in closed form, exactly as :func:`iwr_calib.calibrate.validate.before_after`.
Outputs are written atomically, never over an input, and over existing files only with ``force``.
"""

from __future__ import annotations

import base64
import html
import json
import math
import time
from pathlib import Path

import numpy as np

from iwr_calib import __version__
from iwr_calib.errors import DataError, OutputError, UserError
from iwr_calib.measure.csvio import UNITS
from iwr_calib.files import atomic_write_text, check_output_path, file_sha256

__all__ = ["write_report", "REPORT_NAME", "VIEW_NAME", "SECTIONS"]

REPORT_NAME = "report.html"
VIEW_NAME = "view.html"
SECTIONS = ("summary", "validation", "pose-errors", "parameters", "identifiability", "outliers", "convergence",
            "posterior", "view", "provenance")
MAX_VIEW_ROBOTS = 12      # robots drawn in the 3-D view (measured poses and error vectors: all)
VIEW_ERROR_LENGTH = 0.03  # the largest error vector is drawn about this long (m)

_CSS = """
body { font: 14px/1.45 -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; color: #1a1a1a;
       max-width: 1180px; margin: 0 auto; padding: 0 18px 40px; }
h1 { font-size: 24px; margin: 22px 0 4px; } h2 { font-size: 19px; margin-top: 30px;
     border-bottom: 2px solid #dde; padding-bottom: 3px; } h3 { font-size: 15px; margin: 18px 0 6px; }
table { border-collapse: collapse; margin: 8px 0 12px; font-size: 13px; }
th, td { border: 1px solid #ccd; padding: 3px 8px; text-align: right; vertical-align: top; }
th { background: #eef0f6; } td.l, th.l { text-align: left; }
tr.held td { color: #888; } tr.bad td { background: #fde8e8; }
.note { color: #555; font-size: 13px; } .warn { color: #a33; }
img { max-width: 100%; height: auto; border: 1px solid #eee; margin: 4px 0; }
nav a { margin-right: 10px; } code, pre { font: 12px/1.35 Menlo, Consolas, monospace; }
pre { background: #f6f7f9; padding: 8px; overflow-x: auto; }
iframe { width: 100%; height: 620px; border: 1px solid #ccd; }
ul.dirs li { margin-bottom: 4px; }
"""


# ----------------------------------------------------------------------------- html helpers
def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _table(headers, rows, *, left=(0,), row_classes=None) -> str:
    left = set(left)
    out = ["<table><tr>" + "".join(f'<th class="l">{_e(h)}</th>' if i in left else f"<th>{_e(h)}</th>"
                                   for i, h in enumerate(headers)) + "</tr>"]
    for k, row in enumerate(rows):
        cls = f' class="{row_classes[k]}"' if row_classes and row_classes[k] else ""
        out.append(f"<tr{cls}>" + "".join(f'<td class="l">{_e(c)}</td>' if i in left else f"<td>{_e(c)}</td>"
                                         for i, c in enumerate(row)) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def _img(fig, alt: str) -> str:
    from iwr_calib.present.plots import png_bytes

    data = base64.b64encode(png_bytes(fig)).decode("ascii")
    return f'<img alt="{_e(alt)}" src="data:image/png;base64,{data}">'


def _p(text: str, cls: str = "note") -> str:
    return f'<p class="{cls}">{_e(text)}</p>'


def _num(x, fmt: str = ".4f", scale: float = 1.0) -> str:
    if x is None:
        return "-"
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    return "-" if not math.isfinite(v) else f"{v * scale:{fmt}}"


def _mm(x) -> str:
    return _num(x, ".4f", 1e3)


def _deg(x) -> str:
    return _num(x, ".5f", 180.0 / math.pi)


# ----------------------------------------------------------------------------- inputs
def _read_data(path, units: str, robot):
    from iwr_calib.measure.csvio import read_measurements
    from iwr_calib.calibrate.objectives import Dataset

    meas = read_measurements(path, units=units, ranges=robot.ranges)
    data = Dataset.from_measurements(meas)
    if not (data.has_pose or data.has_position):
        raise DataError(f"{path}: no measured tool pose (x,y,z[,qx,qy,qz,qw]) or wire lengths (r1..r6) to "
                        "validate against")
    return data


def _identification_data(cal_path: Path, prov: dict, robot):
    """The identification data named in the provenance, if still there with the same hash."""
    src, sha = prov.get("source"), prov.get("sha256")
    if not src or not sha:
        return None, None
    for cand in (Path(src), cal_path.parent / Path(src).name, cal_path.parent / src):
        try:
            if cand.is_file() and file_sha256(cand) == sha:
                for units in UNITS:
                    try:
                        return _read_data(cand, units, robot), cand
                    except UserError:
                        continue
        except (OSError, UserError):
            continue
    return None, None


def _load_truth(truth):
    if truth is None:
        return None, None
    if isinstance(truth, dict):
        return truth, None
    p = Path(truth)
    try:
        d = json.loads(p.read_text())
    except FileNotFoundError:
        raise DataError(f"{p}: truth file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise DataError(f"{p}: not a readable truth file ({err})") from None
    if not isinstance(d, dict) or not isinstance(d.get("parameters"), list):
        raise DataError(f"{p}: not a simulation truth file (no 'parameters' list)")
    return d, p


def _chain_path(cal_path: Path):
    for cand in (cal_path.with_suffix(".chain.npz"), Path(str(cal_path) + ".chain.npz")):
        if cand.is_file():
            return cand
    return None


# ----------------------------------------------------------------------------- sections
def _summary(d: dict, cal_path: Path) -> str:
    fit = d.get("fit") or {}
    ident = d.get("identifiability") or {}
    cfg = d.get("robot_config") or {}
    noise = d.get("noise") or {}
    rows = [("robot", f"{d.get('robot_name')} (config '{cfg.get('name')}', family {d.get('robot')})"),
            ("calibration file", cal_path.name),
            ("error model", d.get("model")), ("method", d.get("method")),
            ("objective", {"inverse": "inverse (leg lengths from measured poses)",
                           "forward": "forward (tool poses from the ten readings)"}.get(d.get("objective"),
                                                                                      d.get("objective"))),
            ("poses used", f"{fit.get('n_used')} of {fit.get('n_poses')}"
             + (f" ({len(d.get('outliers') or [])} outlier(s) excluded)" if d.get("outliers") else "")),
            ("parameters", f"{ident.get('rank')} identifiable of {ident.get('n_parameters')}"),
            ("stated noise", f"leg {_num(noise.get('leg_m'), '.4g', 1e3)} mm, position "
                             f"{_num(noise.get('position_m'), '.4g', 1e3)} mm, rotation "
                             f"{_num(noise.get('rotation_rad'), '.4g', 1e6)} urad"),
            ("residuals", f"{fit.get('n_residuals')} (dof {fit.get('dof')})"),
            ("chi2 / reduced chi2", f"{_num(fit.get('chi2'), '.6g')} / {_num(fit.get('reduced_chi2'), '.4g')}"),
            ("rms of normalised residuals", _num(fit.get("rms_weighted"), ".4g"))]
    if "legs_rms_m" in fit:
        rows.append(("leg residuals", f"rms {_mm(fit['legs_rms_m'])} mm, max {_mm(fit.get('legs_max_m'))} mm"))
    if "pos_rms_m" in fit:
        rows.append(("position residuals", f"rms {_mm(fit['pos_rms_m'])} mm"))
    if "rot_rms_rad" in fit:
        rows.append(("orientation residuals", f"rms {_deg(fit['rot_rms_rad'])} deg"))
    rows.append(("fit time", f"{_num(fit.get('seconds'), '.3f')} s"))
    base = d.get("base") or {}
    if base:
        from iwr_calib.model import se3

        ang = np.linalg.norm(se3.log3(se3.quat_to_matrix(np.array(base["quat"], float))))
        rows.append(("base S in M", f"xyz {', '.join(_mm(v) for v in base['xyz'])} mm, rotation "
                                    f"{math.degrees(ang):.5f} deg"
                     + (" (registered in closed form, then identified)" if fit.get("registered_base") else "")))
    note = ""
    if fit.get("reduced_chi2") is not None and fit["reduced_chi2"] > 4:
        note = _p(f"The reduced chi2 is {fit['reduced_chi2']:.3g}: the residuals are larger than the stated "
                  "noise (model errors the model cannot express, or the noise is understated).", "note warn")
    return _table(("item", "value"), rows, left=(0, 1)) + note


def _ba_table(ba: dict) -> str:
    rows = [("RMS position (mm)", "pos_rms_m", _mm), ("Max. position (mm)", "pos_max_m", _mm),
            ("RMS orientation (deg)", "rot_rms_rad", _deg), ("Max. orientation (deg)", "rot_max_rad", _deg),
            ("RMS leg error (mm)", "legs_rms_m", _mm), ("Max. leg error (mm)", "legs_max_m", _mm)]
    out = []
    for label, key, fmt in rows:
        b = (ba.get("before") or {}).get(key)
        a = (ba.get("after") or {}).get(key)
        ratio = f"{b / a:.3g}x" if b is not None and a not in (None, 0) else "-"
        out.append((label, fmt(b), fmt(a), ratio))
    return _table(("errors type", "before calibration", "after calibration", "improvement"), out)


def _pose_error_plots(before: dict, after: dict, labels, has_pose: bool, what: str) -> str:
    from iwr_calib.present.plots import plot_error_histograms, plot_pose_errors

    parts = [f"<h3>Position errors per pose ({_e(what)})</h3>",
             _img(plot_pose_errors(before, after, quantity="position", labels=labels), "position errors per pose")]
    if has_pose:
        parts += [f"<h3>Orientation errors per pose ({_e(what)})</h3>",
                  _img(plot_pose_errors(before, after, quantity="orientation", labels=labels),
                       "orientation errors per pose"),
                  f"<h3>Leg errors per pose ({_e(what)})</h3>",
                  _p("Leg length predicted from the measured tool pose (inverse kinematics) minus the leg reading."),
                  _img(plot_pose_errors(before, after, quantity="legs", labels=labels), "leg errors per pose")]
    parts += ["<h3>Histograms</h3>", _img(plot_error_histograms(before, after), "error histograms")]
    return "\n".join(parts)


def _truth_values(truth: dict | None, d: dict):
    """True values (SI) per parameter of the calibration, or None."""
    if not truth:
        return None, ""
    if truth.get("model") not in (None, d.get("model")):
        return None, (f"The truth is given in model {truth.get('model')!r}, the calibration in "
                      f"{d.get('model')!r}: parameters are not comparable one by one.")
    by_name = {p.get("name"): p for p in truth.get("parameters", []) if isinstance(p, dict)}
    vals, equivalent = [], False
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
    vals = np.array(vals, float)
    if not np.any(np.isfinite(vals)):
        return None, "The truth names none of the calibration's parameters."
    note = ("True values are shown moved along the unidentifiable directions so that the parameters held at "
            "nominal are zero: what an exact calibration would find." if equivalent else
            "True values as simulated; parameters in an unidentifiable combination with a held one absorb its "
            "true value, so they differ from it by design.")
    if (d.get("fit") or {}).get("registered_base") and d.get("model") != "full":
        note += (" The calibration registered the base frame first; its parameters are relative to the registered "
                 "frame, so the comparison is indicative only.")
    return vals, note


def _parameters(d: dict, truth: dict | None, kinds) -> str:
    from iwr_calib.calibrate.parameters import Parameter
    from iwr_calib.present.plots import display_unit, plot_parameter_comparison

    params = d.get("parameters") or []
    true, note = _truth_values(truth, d)
    rows, classes, names, ident_v, std_v, factors, units, dropped = [], [], [], [], [], [], [], []
    for j, p in enumerate(params):
        f, unit = display_unit(p, kinds)
        try:
            descr = Parameter.from_dict(p).describe()
        except (KeyError, ValueError, IndexError):
            descr = p.get("name", "")
        v, s = p.get("value"), p.get("std")
        row = [p.get("name"), descr, unit, _num(v, ".5f", f), _num(s, ".5f", f)]
        if true is not None:
            t = true[j]
            z = (v - t) / s if (v is not None and s and np.isfinite(t)) else None
            row += [_num(t, ".5f", f), _num(None if not np.isfinite(t) else v - t, ".5f", f), _num(z, ".2f")]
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
    parts = [_p("Errors relative to the nominal robot, in mm, mdeg and units of 1e-3 (unitless POE twist "
                "components); the calibration file holds them in SI (m, rad). Standard deviations from the "
                "linearised covariance at the optimum, scaled by the reduced chi2.")]
    if note:
        parts.append(_p(note))
    parts.append(_table(heads, rows, left=(0, 1, 2, len(heads) - 1), row_classes=classes))
    fig = plot_parameter_comparison(names, ident_v, true, std_v if true is not None else std_v, factors=factors,
                                    units=units, dropped=dropped)
    parts.append(_img(fig, "identified parameter errors"))
    return "\n".join(parts)


def _identifiability(d: dict) -> str:
    from iwr_calib.present.plots import plot_singular_values

    ident = d.get("identifiability") or {}
    obs = ident.get("observability") or {}
    rows = [("rank", f"{ident.get('rank')} of {ident.get('n_parameters')} parameters"),
            ("condition number (identifiable columns, scaled)", _num(ident.get("condition_number"), ".4g"))]
    meaning = {"O1": "geometric mean of the singular values / sqrt(m) (Borm & Menq)", "O2": "1 / condition number",
               "O3": "smallest singular value", "O4": "sigma_min^2 / sigma_max (noise amplification)",
               "O5": "1 / sum(1 / sigma_i)"}
    for k in ("O1", "O2", "O3", "O4", "O5"):
        if k in obs:
            rows.append((f"{k}: {meaning[k]}", _num(obs[k], ".4g")))
    parts = [_table(("quantity", "value"), rows)]
    sv = ident.get("singular_values")
    if sv:
        rtol = float(ident.get("rtol", 1e-8))
        parts.append(_img(plot_singular_values(sv, rtol=rtol, rank=ident.get("rank")), "singular values"))
    un = d.get("unidentifiable") or []
    if un:
        parts.append(f"<h3>{len(un)} unidentifiable direction(s), each held at nominal</h3>")
        parts.append('<ul class="dirs">' + "".join(f"<li>{_e(s)}</li>" for s in un) + "</ul>")
    else:
        parts.append(_p("All parameters are identifiable from these data."))
    return "\n".join(parts)


def _outliers(d: dict) -> str:
    outs = d.get("outliers") or []
    if not outs:
        return _p("No pose was rejected as an outlier.")
    rows = []
    for o in outs:
        r = np.array(o.get("residuals") or [], float)
        units = str(o.get("units", ""))
        if "legs" in units or len(r) == 6 and "rx" not in units:
            res = ", ".join(f"{v * 1e3:.4f}" for v in r) + " mm (l1..l6)"
        else:
            res = ", ".join(f"{v * 1e3:.4f}" for v in r[:3]) + " mm"
            if len(r) > 3:
                res += "; " + ", ".join(f"{math.degrees(v):.5f}" for v in r[3:]) + " deg"
        rows.append((o.get("row"), _num(o.get("score"), ".1f"), res))
    return (_p("Data rows (1-based, the header not counted) excluded from the fit; score = largest residual in "
               "robust standard deviations; residuals in physical units.")
            + _table(("data row", "score", "residuals"), rows, left=(2,)))


def _convergence(d: dict) -> str:
    from iwr_calib.present.plots import plot_convergence

    hist = d.get("history") or []
    if not hist:
        return _p(f"No differential-evolution history (method {d.get('method')}).")
    last = hist[-1] if isinstance(hist[-1], dict) else {}
    text = f"{len(hist)} generations"
    if "seconds" in last:
        text += f" in {last['seconds']:.1f} s"
    return _p(text + ".") + _img(plot_convergence(hist), "DE convergence")


def _posterior(d: dict, cal_path: Path, kinds=None) -> tuple[str, list]:
    post = d.get("posterior")
    inputs: list = []
    if not post:
        return _p("No posterior (the calibration was not sampled with MCMC)."), inputs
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
            trows.append((r.get("name"), unit, _num(r.get("mean"), ".5f", f), _num(r.get("std"), ".5f", f),
                          _num(r.get("lo"), ".5f", f), _num(r.get("hi"), ".5f", f), _num(r.get("ess"), ".0f"),
                          _num(r.get("rhat"), ".4f")))
        diag = post.get("diagnostics") or {}
        if diag:
            parts.append(_p(f"max R-hat {_num(diag.get('max_rhat'), '.4f')}, "
                            f"min ESS {_num(diag.get('min_ess'), '.0f')}, "
                            f"mean acceptance {_num(diag.get('acceptance_rate_mean'), '.3f')}; converged: "
                            f"{diag.get('converged')}"))
        parts.append(_table(("parameter", "unit", "mean", "std", "2.5%", "97.5%", "ESS", "R-hat"), trows, left=(0, 1)))
    else:
        parts.append("<pre>" + _e(json.dumps(post, indent=1)[:20000]) + "</pre>")
    chain = _chain_path(cal_path)
    if chain is None:
        parts.append(_p(f"No chain file ({cal_path.with_suffix('.chain.npz').name}) next to the calibration: "
                        "no trace or corner plots."))
        return "\n".join(parts), inputs
    inputs.append(chain)
    try:
        from iwr_calib.bayes.mcmc import Posterior
        from iwr_calib.present.mcmc_plots import plot_corner, plot_traces
    except ImportError as err:
        parts.append(_p(f"Trace and corner plots unavailable ({err}).", "note warn"))
        return "\n".join(parts), inputs
    try:
        p = Posterior.load(chain)
        parts.append(f"<h3>Traces ({_e(chain.name)})</h3>")
        parts.append(_img(plot_traces(p, max_params=6, scale=1e3), "MCMC traces"))
        parts.append("<h3>Corner plot</h3>")
        parts.append(_img(plot_corner(p, max_params=6, scale=1e3), "MCMC corner plot"))
        parts.append(_p("Values x 1e3 (mm, mrad or 1e-3)."))
    except (UserError, ValueError, OSError) as err:
        parts.append(_p(f"Could not plot the chain {chain.name}: {err}", "note warn"))
    return "\n".join(parts), inputs


def _provenance(d: dict, cal_path: Path, data_path, data_sha, ident_path) -> str:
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
    return _table(("item", "value"), rows, left=(0, 1))


# ----------------------------------------------------------------------------- 3-D view
def _error_scale(err: np.ndarray) -> float:
    """A power of ten that draws the largest error vector at most ~VIEW_ERROR_LENGTH long."""
    e = err[np.isfinite(err)]
    m = float(e.max()) if e.size else 0.0
    if m <= 0:
        return 1.0
    return float(10.0 ** max(0, math.floor(math.log10(VIEW_ERROR_LENGTH / m))))


def _view_html(nominal_robot, cal_robot, ghost_geom, data, before, after, title: str):
    """(HTML text of the meshcat scene, a sentence describing it) or (None, reason)."""
    try:
        from iwr_calib.present import view as V
    except ImportError as err:  # pragma: no cover - view.py is part of the package
        return None, f"the 3-D view is unavailable ({err})"
    scene = V.RobotScene(title)
    scene.add_frames(cal_robot.geometry)
    ghost = nominal_robot.with_geometry(ghost_geom)
    if data is None:
        R = [cal_robot.home_readings()]
        labels = ["home"]
    else:
        R = np.column_stack([data.q, data.legs])
        labels = [f"row{int(r)}" for r in data.rows]
    drawn = 0
    step = max(1, int(math.ceil(len(R) / MAX_VIEW_ROBOTS)))
    for i in range(0, len(R), step):
        try:
            scene.add_robot(ghost, R[i], name="nominal", label=labels[i], color=V.GHOST_COLOR,
                            opacity=V.GHOST_OPACITY)
            scene.add_robot(cal_robot, R[i], name="calibrated", label=labels[i])
            drawn += 1
        except UserError:  # loops cannot be closed for this pose
            continue
    scene.add_legend(f"nominal: {nominal_robot.name} as designed, base registered (ghost)", V.GHOST_COLOR)
    scene.add_legend(f"calibrated: {drawn} of {len(R)} configuration(s) drawn", (0.95, 0.55, 0.1))
    text = f"{drawn} configuration(s) of the calibrated robot (solid) and the nominal one (translucent ghost)"
    if data is not None:
        meas = data.T_M_T if data.has_pose else data.position
        scene.add_measured(meas, labels=labels)
        ok_a = after["converged"]
        ok_b = before["converged"]
        sa = _error_scale(after["position"][ok_a])
        sb = _error_scale(before["position"][ok_b])
        P = data.position
        if ok_b.any():
            scene.add_errors(before["predicted"][ok_b, :3, 3], P[ok_b], scale=sb, name=f"errors_nominal_x{sb:g}",
                             color=0x3070FF)
        if ok_a.any():
            scene.add_errors(after["predicted"][ok_a, :3, 3], P[ok_a], scale=sa, name=f"errors_calibrated_x{sa:g}")
        scene.add_legend(f"blue vectors: nominal robot (before, x{sb:g}); red: calibrated robot (after, x{sa:g})")
        text += (f", the {data.n} measured tool poses, and the position errors predicted -> measured of the nominal "
                 f"robot (blue, drawn x{sb:g}) and of the calibrated one (red, drawn x{sa:g})")
    return scene.static_html(), text + "."


# ----------------------------------------------------------------------------- entry point
def write_report(calibration_path, *, data=None, out_dir, force: bool = False, units: str = "si",
                 truth=None, view: bool = True) -> Path:
    """Write ``out_dir/report.html`` (and ``out_dir/view.html``) for the calibration file
    ``calibration_path``; returns the report's path.

    ``data``: a measurement CSV (``units`` ``si`` or ``mm-deg``) to validate on (before/after
    table, per-pose errors, measured poses in the 3-D view).  ``truth``: a simulation truth
    (``truth.json`` of ``iwr-calib simulate`` or its dict) to compare the parameters with; a
    parameter entry's ``equivalent`` value, when present, is used instead of ``value``.
    ``view=False`` skips the 3-D view.  Raises :class:`~iwr_calib.errors.UserError` subclasses
    (``OutputError`` for an existing output without ``force`` or an output that is an input).
    """
    from iwr_calib.calibrate.calfile import load_calibration
    from iwr_calib.model.robot import load_robot_from_dict
    from iwr_calib.calibrate.validate import before_after, pose_errors
    from iwr_calib.calibrate.registration import register_base

    if units not in UNITS:
        raise UserError(f"units must be one of {', '.join(UNITS)}, got {units!r}")
    cal_path = Path(calibration_path)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir}: the report's output must be a directory, and this is a file")
    truth_d, truth_path = _load_truth(truth)
    chain = _chain_path(cal_path)
    inputs = [cal_path] + ([data] if data is not None else []) + ([truth_path] if truth_path else []) \
        + ([chain] if chain else [])
    report_path = out_dir / REPORT_NAME
    view_path = out_dir / VIEW_NAME
    outputs = [report_path] + ([view_path] if view else [])
    for o in outputs:
        check_output_path(o, inputs=inputs, force=force)
    loaded = load_calibration(cal_path)
    d = loaded.data
    nominal_robot = load_robot_from_dict(loaded.robot_config, f"{cal_path}: robot_config")
    cal_robot = nominal_robot.with_geometry(loaded.geometry)
    kinds = tuple(loaded.geometry.kinds)

    dataset, data_sha, what, data_label = None, None, "", ""
    if data is not None:
        dataset = _read_data(data, units, nominal_robot)
        data_sha = dataset.sha256 or file_sha256(data)
        what = f"validation on {dataset.n} poses of {Path(data).name}"
        data_label = "validation data"
    ident_data, ident_path = (None, None)
    if dataset is None:
        ident_data, ident_path = _identification_data(cal_path, d.get("provenance") or {}, nominal_robot)
        if ident_data is not None:
            dataset = ident_data
            what = f"fit on the {dataset.n} identification poses of {ident_path.name} (not a validation)"
            data_label = "identification data"

    parts = [f"<h1>Calibration report: {_e(d.get('robot_name'))}, model {_e(d.get('model'))}</h1>",
             _p(f"{cal_path.name}, made {(d.get('provenance') or {}).get('created', '?')}; report by iwr-calib "
                f"{__version__}. SI inside; mm and degrees here."),
             "<nav>" + "".join(f'<a href="#{s}">{s}</a>' for s in SECTIONS) + "</nav>"]

    def section(sid: str, title: str, body: str) -> None:
        parts.append(f'<section id="{sid}">\n<h2>{_e(title)}</h2>\n{body}\n</section>')

    section("summary", "Summary", _summary(d, cal_path))

    before = after = None
    # the ghost of the 3-D view without data: the nominal robot where the calibration registered it
    g0 = nominal_robot.geometry.copy(base=_pose_matrix(d["nominal_base"])) if d.get("nominal_base") \
        else nominal_robot.geometry
    if dataset is not None:
        ba = before_after(nominal_robot.geometry, loaded.geometry, dataset)
        g0 = nominal_robot.geometry.copy(base=register_base(nominal_robot.geometry, dataset.q, dataset.legs,
                                                            dataset.position))
        before = pose_errors(g0, dataset)
        after = pose_errors(loaded.geometry, dataset)
        if dataset.has_pose:
            from iwr_calib.present.plots import rotation_vectors

            before["rotation_vectors"] = rotation_vectors(before["predicted"], dataset.T_M_T)
            after["rotation_vectors"] = rotation_vectors(after["predicted"], dataset.T_M_T)
        body = [_p(f"{what.capitalize()}. Before: the nominal robot with its base frame registered to these data in "
                   "closed form; after: the calibrated robot. Position error = |predicted - measured| of the tool "
                   "position; orientation error = angle of the rotation between predicted and measured tool "
                   "frames; leg error = leg length predicted from the measured pose minus the reading."),
                _ba_table(ba)]
        nb, na = ba["before"], ba["after"]
        if nb.get("n_closed", dataset.n) < dataset.n or (na and na.get("n_closed", dataset.n) < dataset.n):
            body.append(_p(f"Loops closed: before {nb.get('n_closed')}, after {na.get('n_closed')} of {dataset.n} "
                           "poses (the others are left out of the statistics).", "note warn"))
        section("validation", f"Before / after calibration ({data_label})", "\n".join(body))
        labels = [int(r) for r in dataset.rows]
        section("pose-errors", "Errors per pose", _p("One bar group per pose (data row numbers); before above, "
                                                     "after below, each on its own scale.")
                + _pose_error_plots(before, after, labels, dataset.has_pose, data_label))
    else:
        section("validation", "Before / after calibration",
                _p("No data given (iwr-calib report CAL.json --data DATA.csv), and the identification data named "
                   "in the calibration's provenance were not found with the same SHA-256: no before/after table."))
        section("pose-errors", "Errors per pose", _p("No data: no per-pose errors."))

    section("parameters", "Identified parameters", _parameters(d, truth_d, kinds))
    section("identifiability", "Identifiability", _identifiability(d))
    section("outliers", "Outliers", _outliers(d))
    section("convergence", "Convergence (differential evolution)", _convergence(d))
    post_html, _ = _posterior(d, cal_path, kinds)
    section("posterior", "Posterior (MCMC)", post_html)

    view_text = None
    if view:
        scene_html, view_text = _view_html(nominal_robot, cal_robot, g0, dataset, before, after,
                                           f"iwr-calib: {d.get('robot_name')} calibrated ({d.get('model')})")
        if scene_html is not None:
            atomic_write_text(view_path, scene_html, force=force, inputs=inputs)
            body = (_p(f"Offline meshcat scene ({VIEW_NAME}, next to this report): {view_text} Drag to turn, scroll "
                       "to zoom; the layers can be switched in the scene's Open Controls panel.")
                    + f'<iframe src="{VIEW_NAME}" title="3-D view"></iframe>'
                    + f'<p class="note"><a href="{VIEW_NAME}">Open the 3-D view on its own page</a>.</p>')
        else:
            body = _p(f"No 3-D view: {view_text}.")
    else:
        body = _p("3-D view not requested.")
    section("view", "3-D view", body)
    section("provenance", "Provenance", _provenance(d, cal_path, data, data_sha, ident_path))

    page = ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>iwr-calib report: {_e(cal_path.name)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
            + "\n".join(parts) + "\n</body>\n</html>\n")
    return atomic_write_text(report_path, page, force=force, inputs=inputs)


def _pose_matrix(p: dict) -> np.ndarray:
    from iwr_calib.model import se3

    T = np.eye(4)
    T[:3, :3] = se3.quat_to_matrix(np.array(p["quat"], float))
    T[:3, 3] = p["xyz"]
    return T
