"""The thesis' tables side by side with ours (``iwr-calib thesis``): thesis value, ours, difference, reason.

:func:`thesis_tables` computes every number (nothing is typed but the thesis' printed values
and the errata of ``/data/README.md``): Table 9 through :mod:`iwr_calib.thesis.table9`, Tables
13-15 through :mod:`iwr_calib.thesis.solidworks`, the preset errors of Tables 3/7/8 against the
thesis' DE box through :mod:`iwr_calib.calibrate.presets` and :func:`iwr_calib.calibrate.de.thesis_bounds`.
Rows are in the thesis' units (mm, deg) since they sit next to its printed values; ``numbers``
holds the SI values the README and docs quote (``docs/thesis_numbers.json``).
"""

from __future__ import annotations

import numpy as np

from iwr_calib.thesis.rowutil import DEG, MM, UNIT as _UNIT, row as _row, sort_key

__all__ = ["thesis_tables", "format_tables", "quoted_numbers"]


def _box_rows() -> list[dict]:
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.de import thesis_bounds
    from iwr_calib.calibrate.presets import thesis_errors
    from iwr_calib.model.robot import load_robot

    rows = []
    for tables, robot, model in (("3/8", "thesis_dh", "dh54"), ("7/8", "iwr", "poe60")):
        r = load_robot(robot)
        em = EM.make_error_model(model, r.geometry, r.config)
        ratio = np.abs(thesis_errors(em)) / thesis_bounds(em)
        worst = em.parameters[int(np.argmax(ratio))].name
        rows.append(_row(tables, f"preset errors outside the DE box +/-0.5 ({model}, {em.n} parameters)", None,
                         int((ratio > 1).sum()), "count",
                         f"all inside; the largest is {worst} at {ratio.max():.3f} of its half-width",
                         largest_fraction=float(ratio.max())))
    return rows


def _table9_rows(t9: dict) -> list[dict]:
    rows = []
    th, cons, s = t9["thesis"], t9["thesis_consistency"], t9["settings"]
    for q, unit in (("pos", "m"), ("rot", "rad")):
        u, f = _UNIT[unit]
        for col, k, ours_key in (("before", 0, "before_nominal"), ("after", 1, "after")):
            c = cons[f"{q}_{col}"]
            rnd, pre = s["random"][ours_key], s["preset"][ours_key]
            verdict = ("as a true RMS it is impossible (max/sqrt(25) = "
                       f"{c['least_true_rms'] * f:.4g} {u} > printed); sqrt(sum)/N and mean |e| both fit "
                       f"({c['least_sqrt_sum_over_n'] * f:.4g} <= printed <= {c['least_true_rms'] * f:.4g}, resp. "
                       f"<= {c['max'] * f:.4g})") \
                if not c["true_rms_possible"] and c["sqrt_sum_over_n_possible"] and c["mean_abs_possible"] else \
                f"consistent with a true RMS, sqrt(sum)/N and mean |e| (max/sqrt(25) = {c['least_true_rms'] * f:.4g} {u})"
            rows.append(_row("9", f"{'position' if q == 'pos' else 'orientation'} 'RMS' {col}", th[f"{q}_rms_{unit}"][k] * f,
                             rnd[f"{q}_thesis_{unit}"] * f, u,
                             "thesis inconsistency: " + verdict + "; ours = random tolerance errors, sqrt(sum)/N "
                             f"(mean |e| {rnd[f'{q}_mean_{unit}'] * f:.4g})" + (", nominal frame" if col == "before" else ""),
                             ours_true_rms=rnd[f"{q}_rms_{unit}"] * f, ours_mean_abs=rnd[f"{q}_mean_{unit}"] * f,
                             preset_thesis_def=pre[f"{q}_thesis_{unit}"] * f,
                             preset_true_rms=pre[f"{q}_rms_{unit}"] * f))
            rows.append(_row("9", f"{'position' if q == 'pos' else 'orientation'} max {col}", th[f"{q}_max_{unit}"][k] * f,
                             rnd[f"{q}_max_{unit}"] * f, u,
                             ("our limitation: the thesis' random draw is unknown; tolerance-level errors give the "
                              "same order" if col == "before" else
                              "at the tracker's noise level (0.003 mm, 3e-6 rad per axis) in both"),
                             preset=pre[f"{q}_max_{unit}"] * f))
    return rows


def _solidworks_rows(sw) -> list[dict]:
    rows = []
    floor = sw.noise_floor
    for table, key, label in (("14", "legs_rms_m", "leg RMS"), ("14", "legs_max_m", "leg max"),
                              ("15", "pos_rms_m", "position RMS"), ("15", "pos_max_m", "position max"),
                              ("15", "rot_rms_rad", "orientation RMS"), ("15", "rot_max_rad", "orientation max")):
        u, f = _UNIT[key.rsplit("_", 1)[1]]
        for col in ("before", "after"):
            ours = getattr(sw, col)[key] * f
            if col == "before" and key.startswith("rot") and sw.thesis["before"][key] == 0.0:
                why = "the thesis' 'before' orientations are Table 12's (zero by construction)"
            elif col == "before":
                why = ("ours: nominal model with the measurement frame registered (which absorbs the thesis' 1 mm "
                       "q2 assembly error with the frame offset, row 13/14); in the thesis' own frame see the row "
                       "'thesis' nominal frame'")
            else:
                fk = {"legs_rms_m": "legs_rms_m", "pos_rms_m": "pos_rms_m", "rot_rms_rad": "rot_rms_rad"}.get(key)
                why = (f"ours at the wire-rounding noise floor ({floor[fk] * f:.4g} {u})" if fk else
                       "ours at the wire-rounding noise floor") + "; thesis DE stopped above it"
            if table == "14" and col == "after":
                why += "; erratum applied: pose 45 d5 'after' 556.13 is 516.13"
            rows.append(_row(table, f"verification poses 26-45, {label} {col}", sw.thesis[col][key] * f, ours, u, why))
    off = np.array(sw.base_xyz_m) * MM
    rows.append(_row("13", "measurement frame {w} in S (x, y, z)", None, [round(float(v), 3) for v in off], "mm",
                     "identified with the base; x = -1 mm is the thesis' assembly error of q2 "
                     f"(rotation {sw.base_rotation_rad * DEG:.4f} deg)"))
    idl = sw.identifiability
    rows.append(_row("13", "identifiable parameters (full model, poses 1-25)", None, int(idl["rank"]), "count",
                     f"of {idl['n_parameters']}: joints never moved: {', '.join(idl['joints_never_moved']) or 'none'}; "
                     "Table 13 lists values for the 60 poe60 errors (Eq. 35) from the same 25 poses"))
    for o in sw.outliers:
        rows.append(_row("11", f"pose {o['pose']} rejected", None, None, "", "erratum (reading): " + o["explanation"]["text"]))
    return rows


def _thesis_frame_rows(sw, frame: dict) -> list[dict]:
    """Tables 14-15 'before' in the thesis' definition: the nominal robot in its fixed frame (recovered from d_b)."""
    xyz = np.array(frame["xyz_m"]) * MM
    rows = [_row("14", "thesis' nominal frame {w} in S, fitted to its d_b", None, [round(float(v), 3) for v in xyz], "mm",
                 f"the frame the thesis' 'before' used (printed nowhere): with it the nominal CAD robot reproduces "
                 f"Table 14's 'before' legs to {frame['d_b_rms_m'] * MM:.4f} mm rms ({frame['d_b_max_m'] * MM:.4f} max; "
                 f"noise floor {sw.noise_floor['legs_rms_m'] * MM:.4f}); rotation "
                 f"{frame['rotation_rad'] * DEG:.4f} deg; our registered frame differs by "
                 f"{np.linalg.norm(xyz - np.array(sw.base_xyz_m) * MM):.3f} mm")]
    b = frame["before"]
    for table, key, label in (("14", "legs_rms_m", "leg RMS"), ("14", "legs_max_m", "leg max"),
                              ("15", "pos_rms_m", "position RMS"), ("15", "pos_max_m", "position max")):
        u, f = _UNIT[key.rsplit("_", 1)[1]]
        rows.append(_row(table, f"poses 26-45, {label} before, thesis' nominal frame", sw.thesis["before"][key] * f,
                         b[key] * f, u, "the thesis' definition (nominal robot, fixed frame): reproduced; the "
                         f"registered 'before' is {sw.before[key] * f:.4g} {u}: the difference is the frame offset"))
    return rows


def _table13_rows(t13: dict) -> list[dict]:
    rows = [_row("13", "poe60 on poses 1-25: identifiable / outside box / at box / unidentifiable", None,
                 [t13["counts"][k] for k in ("identifiable", "outside box", "at box", "unidentifiable")], "count",
                 f"rank {t13['rank']} of {t13['n_parameters']}; the thesis' axes are not unit vectors: |v1| = "
                 f"{t13['thesis_axis_norms']['v1']:.4f}, |w3| = {t13['thesis_axis_norms']['w3']:.4f} (q1, q3 never "
                 "move: any value fits)")]
    for r in t13["rows"]:
        rows.append(_row("13", f"{r['no']} {r['symbol']} = our {r['ours_parameter']}", r["thesis_compared"], r["ours"],
                         r["unit"], f"{r['status']}: {r['reason']}"))
    return rows


def _explanation_rows(ex: dict) -> list[dict]:
    """Tables 2, 3, 5, 8: the computations of :mod:`iwr_calib.thesis.explain`."""
    t2, t5, t8, sc = ex["table2_legs"], ex["table5"], ex["table8"], ex["sd_scale"]
    lo, hi = (x * MM for x in t2["stroke_m"])
    rows = [_row("2", f"printed poses (38 of 100): legs in the {lo:.0f}-{hi:.0f} mm stroke", None,
                 t2["in_stroke"], "count",
                 f"of {t2['n_legs']} legs ({t2['poses_all_in_stroke']} poses with all six): the legs of the printed poses "
                 f"run {t2['min_m'] * MM:.0f}-{t2['max_m'] * MM:.0f} mm (inverse kinematics, preset errors): the poses were "
                 "drawn independently of the readings and are not reachable; we draw reachable poses")]
    for label, key, th in (("length", "err_length_m", ex["table5_thesis"]["err_length_m"]),
                           ("angle", "err_angle_rad", ex["table5_thesis"]["err_angle_rad"])):
        u, f = _UNIT[key.rsplit("_", 1)[1]]
        rows.append(_row("5", f"dh36 with noise, RMS {label} error, {t5['n_poses']} poses (thesis 100)", th * f,
                         t5["ours"][key] * f, u,
                         f"the poses: on Table 2's printed poses (same noise) ours is {t5['table2'][key] * f:.3g} {u}; "
                         f"their spread (legs up to {t5['table2']['legs_max_m'] * MM:.0f} mm) makes the length "
                         f"std {t5['std_length_ratio']:.1f}x smaller than on our reachable poses (legs up to "
                         f"{t5['ours']['legs_max_m'] * MM:.0f} mm)", table2_poses=t5["table2"][key] * f))
    rows.append(_row("8", f"poe60 with noise, RMS hexapod error, {t8['n_poses']} poses (thesis 100)",
                     ex["table8_thesis_err_hexapod_m"] * MM, t8["ours"]["err_hexapod_m"] * MM, "mm",
                     f"the poses: on Table 2's printed poses ours is {t8['table2']['err_hexapod_m'] * MM:.3g} mm "
                     f"(std {t8['std_length_ratio']:.1f}x smaller than on ours)",
                     table2_poses=t8["table2"]["err_hexapod_m"] * MM))
    rows.append(_row("3/5", "thesis std / linearised std on its own poses (lengths mm, angles rad)", None,
                     [round(sc["m_median"], 5), round(sc["rad_median"], 5)], "",
                     f"the same factor for lengths ({sc['m_min']:.3g}-{sc['m_max']:.3g}) and angles "
                     f"({sc['rad_min']:.3g}-{sc['rad_max']:.3g}): no unit slip; the thesis' std are those of a noise "
                     f"~{1 / sc['rad_median']:.0f}x smaller than its stated 0.003 mm / 3e-6 rad; the cause of the "
                     "factor is not found (Tables 3, 4, 5 against each other: rows 3/5, 4/5)"))
    return rows


_STATUS = [  # tables without a number computed here: what they are and where they are used
    ("1", "nominal DH parameters", "input: robots/config (not recomputed)"),
    ("4/5/6", "DH identification (DE, MCMC)", "notebooks 02-03; Tables 2-5, 8: see the rows 2, 3/5, 4/5, 5, 8 and "
     "3.1.2 (the first-order model)"),
    ("8", "b_t6z nominal 231.6", "erratum: a copy error for 0 (data README); errors unaffected"),
    ("10", "P_e2 = (-130.92, -60) mm", "erratum: (-103.92, -60) mm (data README)"),
    ("11", "leg numbering", "erratum: Table 11's leg i is Table 8's leg i+2 (data README)"),
    ("12", "wire lengths", "input: data/solidworks_ch5.csv (0.01 mm rounding = our noise floor)"),
]


def quoted_numbers(t9: dict, sw, frame: dict, t13: dict, ex: dict) -> dict:
    """The SI numbers the README/docs quote (``docs/thesis_numbers.json``); each key names its source."""
    pre, rnd = t9["settings"]["preset"], t9["settings"]["random"]
    return {
        "table9_preset_before_registered_pos_rms_m": pre["before_registered"]["pos_rms_m"],
        "table9_preset_before_nominal_pos_rms_m": pre["before_nominal"]["pos_rms_m"],
        "table9_preset_before_nominal_pos_thesis_m": pre["before_nominal"]["pos_thesis_m"],
        "table9_preset_after_pos_rms_m": pre["after"]["pos_rms_m"],
        "table9_preset_after_vs_measured_pos_rms_m": pre["after_vs_measured"]["pos_rms_m"],
        "table9_random_before_nominal_pos_rms_m": rnd["before_nominal"]["pos_rms_m"],
        "table9_random_before_nominal_pos_thesis_m": rnd["before_nominal"]["pos_thesis_m"],
        "table9_random_before_nominal_pos_max_m": rnd["before_nominal"]["pos_max_m"],
        "table9_random_after_pos_thesis_m": rnd["after"]["pos_thesis_m"],
        "solidworks_frame_offset_m": list(sw.base_xyz_m),
        "solidworks_after_legs_rms_m": sw.after["legs_rms_m"],
        "solidworks_after_pos_rms_m": sw.after["pos_rms_m"],
        "solidworks_noise_floor_pos_rms_m": sw.noise_floor["pos_rms_m"],
        "solidworks_noise_floor_legs_rms_m": sw.noise_floor["legs_rms_m"],
        "solidworks_thesis_after_legs_rms_m": sw.thesis["after"]["legs_rms_m"],
        "solidworks_thesis_after_legs_max_m": sw.thesis["after"]["legs_max_m"],
        "solidworks_thesis_frame_xyz_m": list(frame["xyz_m"]),
        "solidworks_thesis_frame_d_b_rms_m": frame["d_b_rms_m"],
        "solidworks_before_thesis_frame_legs_rms_m": frame["before"]["legs_rms_m"],
        "solidworks_before_thesis_frame_pos_rms_m": frame["before"]["pos_rms_m"],
        "solidworks_before_registered_legs_rms_m": sw.before["legs_rms_m"],
        "solidworks_before_registered_pos_rms_m": sw.before["pos_rms_m"],
        "table13_rank": t13["rank"],
        "table13_counts": [t13["counts"][k] for k in ("identifiable", "outside box", "at box", "unidentifiable")],
        "table2_legs_in_stroke": ex["table2_legs"]["in_stroke"],
        "table2_legs_max_m": ex["table2_legs"]["max_m"],
        "table5_err_length_ours_m": ex["table5"]["ours"]["err_length_m"],
        "table5_err_length_table2_poses_m": ex["table5"]["table2"]["err_length_m"],
        "table5_std_length_ratio": ex["table5"]["std_length_ratio"],
        "table5_std_angle_ratio": ex["table5"]["ours"]["std_angle_rad"] / ex["table5"]["table2"]["std_angle_rad"],
        "table5_ours_legs_range_m": [ex["table5"]["ours"]["legs_min_m"], ex["table5"]["ours"]["legs_max_m"]],
        "table5_thesis_err_length_m": ex["table5_thesis"]["err_length_m"],
        "table8_thesis_err_hexapod_m": ex["table8_thesis_err_hexapod_m"],
        "table8_err_hexapod_ours_m": ex["table8"]["ours"]["err_hexapod_m"],
        "table8_err_hexapod_table2_poses_m": ex["table8"]["table2"]["err_hexapod_m"],
        "table8_std_length_ratio": ex["table8"]["std_length_ratio"],
        "thesis_std_scale_length": ex["sd_scale"]["m_median"],
        "thesis_std_scale_angle": ex["sd_scale"]["rad_median"],
    }


def _figure_rows(f11: dict) -> list[dict]:
    rows = []
    for s in f11["subsets"]:
        a, b = s["poses"][0], s["poses"][-1]
        rows.append(_row("Fig. 11", f"dh54, 15 consecutive poses {a}-{b}: LM SS", 1e-22, s["lm_ss_mm2"], "mm^2",
                         f"the same small value for every set, as the thesis; our DE (whitened, "
                         f"{f11['generations']} generations, NP {f11['population']}) goes from {s['de_ss_mm2'][0]:.3g} "
                         f"to {s['de_ss_mm2'][-1]:.3g} mm^2, the thesis' DE needed hours", de_ss_mm2=s["de_ss_mm2"][-1]))
    return rows


def fidelity_numbers(fo: dict, pub: dict, eb: dict, incon: dict, f11: dict, ex: dict) -> dict:
    """The SI numbers of the second fidelity pass that the README/docs/notebooks quote."""
    sr, p1, p2 = ex["std_ratios"], pub["publication1"], pub["publication2"]
    a4 = next(r for r in fo["symmetry_break"] if r["parameter"] == "link4.dh.a")
    real = fo["fits"]["exact"]
    return {
        "table5_over_table4_std": [sr["table5_over_table4"][k] for k in ("median", "min", "max", "n")],
        "table5_over_table3_std": [sr["table5_over_table3"][k] for k in ("min", "max", "n")],
        "table9_random_before_nominal_pos_mean_m": None,       # filled by thesis_tables
        "first_order_da4_break_max_m": a4["first_order"]["max_m"], "first_order_da4_break_rms_m": a4["first_order"]["rms_m"],
        "exact_da4_break_max_m": a4["exact"]["max_m"],
        "first_order_model_error_preset_max_m": fo["model_error"]["preset"]["max_m"],
        "first_order_model_error_preset_rms_m": fo["model_error"]["preset"]["rms_m"],
        "first_order_own_data_link4_error_max": max(abs(v) for v in fo["fits"]["first_order"]["link4_error"].values()),
        "first_order_exact_robot_da4_error_m": real["link4_error"]["link4.dh.a"],
        "first_order_exact_robot_dd4_error_m": real["link4_error"]["link4.dh.d"],
        "first_order_exact_robot_legs_rms_m": real["legs_rms_m"],
        "publication1_da4_error_m": p1["publication_da4_error_m"],
        "publication2_rho_a4_a1x": p2["rho_a4_a1x"],
        "publication2_vs_6_null_group_max_mm": p2["p2_vs_p6_null_group_max_mm"],
        "publication2_vs_6_other_max_mm": p2["p2_vs_p6_other_max_mm"],
        "alpha_signs_H_position_difference_max_m": incon["alpha"]["H_position_difference_max_m"],
        "budget_carriage_share_position": eb["position"]["exact"]["carriage_share_of_mean"],
        "budget_carriage_share_position_variance": eb["position"]["exact"]["carriage_share_of_variance"],
        "budget_carriage_share_orientation": eb["orientation"]["exact"]["carriage_share_of_mean"],
        "budget_position_max_m": eb["position"]["exact"]["robot"]["max"],
        "budget_position_mean_m": eb["position"]["exact"]["robot"]["mean"],
        "budget_first_order_vs_exact_max_m": eb["position"]["first_order_vs_exact_max"],
        "ch6_table15_rot_rms_rad": incon["conclusions"]["table15_rot_rms_rad"],
        "ch6_table15_rot_max_rad": incon["conclusions"]["table15_rot_max_rad"],
        "ch6_table15_pos_rms_m": incon["conclusions"]["table15_pos_rms_m"],
        "carriage_identifiable_poe60": incon["carriage"]["poe60"]["identifiable"],
        "carriage_identifiable_dh54": incon["carriage"]["dh54"]["identifiable"],
        "solidworks_frame_difference_m": incon["frame_offset"]["difference_m"],
        "solidworks_frame_difference_norm_m": incon["frame_offset"]["norm_m"],
        "figure11_lm_ss_mm2": [s["lm_ss_mm2"] for s in f11["subsets"]],
        "figure11_de_ss_mm2": [s["de_ss_mm2"][-1] for s in f11["subsets"]],
    }


def thesis_tables(seed: int = 0, quick: bool = False, out_dir=None, force: bool = False) -> dict:
    """All rows, the catalog of every table and the quoted numbers (JSON-ready).  Without ``quick`` and with
    ``out_dir``, also Figures 11 and 18 and Publication 4's Figs. 5-6 as PNGs in ``out_dir`` (and Figure 18's
    row); ``quick`` changes no number."""
    from iwr_calib.model.robot import load_robot
    from iwr_calib.thesis.demo import limit_blas_threads
    from iwr_calib.calibrate.objectives import Noise
    from iwr_calib.thesis import fidelity_rows as FR
    from iwr_calib.thesis import inconsistencies as INC
    from iwr_calib.thesis.catalog import catalog
    from iwr_calib.thesis.error_budget import error_budget
    from iwr_calib.thesis.explain import explanations
    from iwr_calib.thesis.figures import figure11
    from iwr_calib.thesis.first_order import first_order_side_by_side
    from iwr_calib.thesis.publications import publication_summaries
    from iwr_calib.thesis.solidworks import load_solidworks, reproduce
    from iwr_calib.thesis.table13 import nominal_frame_before, table13, thesis_frame
    from iwr_calib.thesis.table9 import table9

    robot = load_robot("iwr")
    t9 = table9(robot, seed=seed)
    with limit_blas_threads(1):
        sw = reproduce(robot)
        data = load_solidworks(robot=robot)
        frame = thesis_frame(robot, data, sw.thesis)
        frame["before"] = nominal_frame_before(robot, data, frame.pop("base"))
        fl = sw.noise_floor
        t13 = table13(robot, data, Noise(leg=fl["legs_rms_m"], position=fl["pos_rms_m"],
                                         rotation=max(fl["rot_rms_rad"], 1e-6)))
        ex = explanations(seed)
        fo = first_order_side_by_side(seed=seed)
        pub = publication_summaries(fo, seed=seed)
        f11 = figure11(seed=seed)
    eb, budget_fig = error_budget(seed=seed, figure=not quick and out_dir is not None)
    incon = {"conclusions": INC.conclusions_vs_table15(sw), "alpha": INC.alpha_signs(seed=seed),
             "carriage": INC.carriage_identifiable(seed=seed), "frame_offset": INC.frame_offset(sw, frame)}
    rows = _box_rows() + _table9_rows(t9) + _solidworks_rows(sw) + _thesis_frame_rows(sw, frame) + _table13_rows(t13)
    rows += _explanation_rows(ex) + FR.std_ratio_rows(ex["std_ratios"]) + FR.first_order_rows(fo)
    rows += FR.publication_rows(pub) + FR.budget_rows(eb)
    rows += FR.inconsistency_rows(incon["conclusions"], incon["alpha"], incon["carriage"], incon["frame_offset"])
    rows += [_row(t, item, None, None, "", why) for t, item, why in _STATUS]
    rows.sort(key=lambda r: sort_key(r["table"]))
    rows += _figure_rows(f11)
    numbers = quoted_numbers(t9, sw, frame, t13, ex)
    numbers.update(fidelity_numbers(fo, pub, eb, incon, f11, ex))
    numbers["table9_random_before_nominal_pos_mean_m"] = t9["settings"]["random"]["before_nominal"]["pos_mean_m"]
    for r in pub["publication1"]["rows"]:
        r.pop("symbol", None)
    for f in fo["fits"].values():
        f.pop("theta", None)
    out: dict = {"rows": rows, "catalog": catalog(), "table9": t9, "table13": t13, "solidworks_thesis_frame": frame,
                 "explanations": ex, "first_order": fo, "publications": pub, "error_budget": eb,
                 "inconsistencies": incon, "figure11": f11, "numbers": numbers, "seed": seed, "quick": quick,
                 "figures": []}
    if not quick and out_dir is not None:
        from iwr_calib.thesis.figures import write_figures

        paths, f18 = write_figures(out_dir, f11, budget_fig, seed=seed, force=force)
        out["figures"] = [str(p) for p in paths]
        out["figure18"] = f18
        out["rows"].append(_row("Fig. 18", "dh36 posterior, 100 noisy poses: max R-hat / min ESS (36 parameters)", None,
                                [round(f18["max_rhat"], 4), round(f18["min_ess"])], "",
                                f"{f18['n_samples']} samples in {f18['n_chains']} chains, {f18['seconds']:.0f} s; "
                                + ("converged (R-hat < 1.01, ESS >= 400)" if f18["converged"] else "NOT converged")))
    return out


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, list):
        return "(" + ", ".join(f"{x:g}" for x in v) + ")"
    if isinstance(v, (int, np.integer)):
        return str(v)
    return f"{v:.4g}"


def format_tables(res: dict) -> str:
    """The rows as text, then Table 9 side by side in both definitions and both error settings."""
    lines = [f"{'table':6s} {'item':52s} {'unit':5s} {'thesis':>10s} {'ours':>10s} {'diff':>10s}  reason"]
    for r in res["rows"]:
        lines.append(f"{r['table']:6s} {r['item'][:52]:52s} {r['unit']:5s} {_fmt(r['thesis']):>10s} "
                     f"{_fmt(r['ours']):>10s} {_fmt(r['difference']):>10s}  {r['reason']}")
    t9 = res["table9"]
    lines += ["", "Table 9 side by side (25 validation poses vs the true poses; mm): RMS = sqrt(mean e^2), "
              "sqrt(sum)/N = sqrt(sum e^2)/N = RMS/5, mean = mean |e| (the thesis' 'RMS' fits the last two)",
              f"{'setting':8s} {'column':18s} {'RMS':>10s} {'sqrt(sum)/N':>11s} {'max':>10s} {'mean':>10s}"]
    th = t9["thesis"]
    lines.append(f"{'thesis':8s} {'before':18s} {'-':>10s} {th['pos_rms_m'][0] * MM:11.4g} {th['pos_max_m'][0] * MM:10.4g} "
                 f"{'(same)':>10s}")
    lines.append(f"{'thesis':8s} {'after':18s} {'-':>10s} {th['pos_rms_m'][1] * MM:11.4g} {th['pos_max_m'][1] * MM:10.4g} "
                 f"{'(same)':>10s}")
    for name in ("preset", "random"):
        for col in ("before_nominal", "before_registered", "after", "after_vs_measured"):
            d = t9["settings"][name][col]
            lines.append(f"{name:8s} {col:18s} {d['pos_rms_m'] * MM:10.4g} {d['pos_thesis_m'] * MM:11.4g} "
                         f"{d['pos_max_m'] * MM:10.4g} {d['pos_mean_m'] * MM:10.4g}")
    t13 = res.get("table13")
    if t13:
        lines += ["", "Table 13 side by side (poe60 on Solidworks poses 1-25; mm, axis components unitless; Table 8's "
                  "leg numbering, ours = Table 11's leg i-2)",
                  f"{'No.':>3s} {'symbol':6s} {'ours':14s} {'th. nominal':>11s} {'th. ident.':>10s} {'CAD':>10s} "
                  f"{'ours':>10s} {'diff':>9s}  status"]
        for r in t13["rows"]:
            lines.append(f"{r['no']:3d} {r['symbol']:6s} {r['ours_parameter']:14s} {r['thesis_nominal']:11.4f} "
                         f"{r['thesis_identified']:10.4f} {r['cad_nominal']:10.4f} {r['ours']:10.4f} "
                         f"{r['difference']:9.4f}  {r['status']}")
        lines += [f"rank {t13['rank']} of {t13['n_parameters']}; the directions the 25 poses do not determine:"]
        lines += ["  " + u for u in t13["unidentifiable"]]
    if res.get("catalog"):
        from iwr_calib.thesis.catalog import format_catalog

        lines += format_catalog(res["catalog"])
    for f in res.get("figures", []):
        lines.append(f"wrote {f}")
    return "\n".join(lines)
