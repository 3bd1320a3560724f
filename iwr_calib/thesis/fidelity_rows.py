"""Rows of ``iwr-calib thesis`` for the second fidelity pass: the first-order DH model, the publications'
own results (Publications 1, 2, 4, 6), the thesis' standard deviations compared table to table, and
the thesis' inconsistencies.  Every number comes from the computations named in each builder; the
thesis' printed values are the only ones typed."""

from __future__ import annotations

from iwr_calib.thesis.rowutil import DEG, MM, UNIT, row

__all__ = ["first_order_rows", "publication_rows", "budget_rows", "std_ratio_rows", "inconsistency_rows"]


def _u(unit: str) -> tuple[str, float]:
    return UNIT.get(unit, ("", 1.0))


def first_order_rows(fo: dict) -> list[dict]:
    """:func:`iwr_calib.thesis.first_order.first_order_side_by_side` as rows (table "3.1.2")."""
    rows = []
    for s in fo["symmetry_break"]:
        u, f = _u(s["unit"])
        rows.append(row("3.1.2", f"null set of {s['parameter']} ({s['step'] * f:+.3g} {u}, A_i kept in place): "
                        "max leg change", None, s["first_order"]["max_m"] * MM, "mm",
                        f"dh54-linear (the thesis' first order, Eqs. 25/29) changes the legs by "
                        f"{s['first_order']['max_m'] * MM:.2g} mm max ({s['first_order']['rms_m'] * MM:.2g} rms); "
                        f"the exact dh54 by {s['exact']['max_m'] * MM:.1g} mm (round-off): only the approximation "
                        "separates this parameter from the A_i", exact_mm=s["exact"]["max_m"] * MM))
    me = fo["model_error"]
    rows.append(row("3.1.2", "Eq. 29 leg error at the preset errors (first order - exact, max)", None,
                    me["preset"]["max_m"] * MM, "mm",
                    f"the neglected second-order terms: {me['preset']['rms_m'] * MM:.2g} mm rms at Table 3's errors, "
                    f"{me['random']['max_m'] * MM:.2g} mm max at random tolerance-level errors "
                    f"({me['random']['n_robots']} robots): the laser tracker's noise level (0.003 mm)"))
    own, real = fo["fits"]["first_order"], fo["fits"]["exact"]
    a, b = fo["block"]
    l4 = own["link4_error"]
    rows.append(row("3.1.2", f"all 54 by LM on first-order data (poses {a + 1}-{b}): largest link-4 error", None,
                    max(abs(l4["link4.dh.d"]), abs(l4["link4.dh.a"])) * MM, "mm",
                    f"the thesis' simulation (legs from the same approximation): every error recovered (others to "
                    f"{own['others_max_abs_m'] * MM:.1g} mm), as Publication 1; the smallest column-scaled singular "
                    f"value is {own['relative_sv_min']:.1g} of the largest: second-order information"))
    e4 = real["link4_error"]
    rows.append(row("3.1.2", "all 54 by LM on an exact robot's data: da4, dd4 error", None,
                    [round(e4["link4.dh.a"] * MM, 4), round(e4["link4.dh.d"] * MM, 4)], "mm",
                    f"what a real robot gives: link 4's values are wrong by more than their true size (da4 "
                    f"{real['link4_true']['link4.dh.a'] * MM:.4f}, dd4 {real['link4_true']['link4.dh.d'] * MM:.4f} mm; "
                    f"dalpha4 off by {e4['link4.dh.alpha'] * DEG:.3f} deg), the A_i by up to "
                    f"{real['others_max_abs_m'] * MM:.2f} mm; leg residual {real['legs_rms_m'] * MM:.2g} mm rms (model "
                    f"error); random tolerance errors: up to {fo['random_link4_length_error_max_m'] * MM:.2f} mm; exact "
                    f"dh54 fits to {fo['fits']['dh54_exact']['legs_rms_m'] * MM:.1g} mm with link 4 held"))
    nz = fo["noise"]
    rows.append(row("3.1.2", "first-order data with laser-tracker noise: std of da4, dd4", None,
                    [round(nz["link4_std"]["link4.dh.a"] * MM, 4), round(nz["link4_std"]["link4.dh.d"] * MM, 4)], "mm",
                    f"linearised, {fo['n_poses']} poses: link 4 is determined to about a millimetre, against "
                    f"{nz['others_length_std_median_m'] * MM:.2g} mm (median) for the other lengths"))
    return rows


def publication_rows(pub: dict) -> list[dict]:
    """:func:`iwr_calib.thesis.publications.publication_summaries` as rows (tables "P1 T2" ... "P6 T1")."""
    pr, p1, p2, fr = pub["presets"], pub["publication1"], pub["publication2"], pub["publication6_frame"]
    rows = [row("P6 T1", "54 rows (thesis Table 3 complete): preset errors = ours", None,
                pr["publication6_table1"]["max_difference"], "SI",
                "largest difference from iwr_calib.calibrate.presets on all 54 rows (the A_5, A_6 rows the transcribed "
                "thesis lacks included); rows 1-24 equal thesis Table 3's; it prints the two std exponents the "
                "thesis lost (data README)"),
            row("P6 T1", "A_i nominal: printed vs ours turned by -90 deg about z", None,
                fr["max_difference_turned_m"] * MM, "mm",
                f"erratum: Publication 6 prints the A_i in a turned frame ((x, y) -> (y, -x)); as printed they "
                f"differ from Table 3's by up to {fr['max_difference_as_is_m'] * MM:.0f} mm"),
            row("P1 T2/3", "DE on 15 noise-free poses: largest error of da4, dd4 / other lengths", None,
                [p1["publication_link4_error_max"] * MM, p1["publication_other_length_error_max"] * MM], "mm",
                f"the publication recovers all 54 (da4 to {p1['publication_da4_error_m'] * MM:.2g} mm) because its "
                "data come from its own first-order model: ours does the same on such data (rows 3.1.2) and cannot "
                "on an exact robot's; preset errors = ours on all 54 rows "
                f"(largest difference {pr['publication1_tables_2_3']['max_difference']:.0g})"),
            row("P2 T1", "Fig. 3 parameters 'not too correlated': rho(da4, da1x) in our posterior", None,
                p2["rho_a4_a1x"], "",
                f"exact dh54, 100 noise-free poses, linearised posterior with a prior of 10x the tolerances: da4 and "
                f"da1x are one null direction (rho {p2['rho_a4_a1x']:+.3f}), dalpha1 and dl5 are not correlated "
                f"(|rho| <= {p2['max_abs_rho_alpha1_l5_with_others']:.2f}); the thesis' own Ch. 4.2 reads the "
                "da4-da1x correlation off Fig. 12"),
            row("P2 T1", "means minus assumed: link 4 and A_i / the other 32 (largest, lengths)", None,
                [p2["p2_null_group_length_error_max_mm"], p2["p2_other_length_error_max_mm"]], "mm",
                f"the {p2['n_null_group']} parameters of the four null directions wander (Publication 6's run of the "
                f"same setting differs from Publication 2's by up to {p2['p2_vs_p6_null_group_max_mm']:.2g} mm there, "
                f"{p2['p2_vs_p6_other_max_mm']:.1g} mm elsewhere): not determined by exact kinematics"),
            row("P3", "accuracy requirement of the assembly (+/-0.1 mm)", 0.1, None, "mm",
                "Publication 3's specification (Sec. 2; splice plates +/-0.1 mm, Sec. 4.1); see the README for how far "
                "calibration gets (Table 9 rows, Solidworks rows)")]
    return rows


def budget_rows(eb: dict) -> list[dict]:
    """:func:`iwr_calib.thesis.error_budget.error_budget` numbers as rows (table "P4 F5/6")."""
    p, o, s = eb["position"], eb["orientation"], eb["settings"]
    rows = [row("P4 F5", "carriage share of the tool position error (mean error, carriage alone / robot)", 0.8,
                p["exact"]["carriage_share_of_mean"], "",
                f"exact kinematics, {s['robots']} robots at the error limits (random signs) x {s['poses']} poses in the "
                f"paper's ranges; first order {p['first_order']['carriage_share_of_mean']:.3f}; share of the "
                f"variances {p['exact']['carriage_share_of_variance']:.3f} (the paper: 'about 80 %')"),
            row("P4 F5", "largest tool position error at the error limits", 10.0, p["exact"]["robot"]["max"] * MM, "mm",
                f"the paper: 'not greater than 10 mm'; mean {p['exact']['robot']['mean'] * MM:.2f} mm (carriage alone "
                f"{p['exact']['carriage']['mean'] * MM:.2f}, hexapod alone {p['exact']['hexapod']['mean'] * MM:.2f}); "
                f"first order - exact at most {p['first_order_vs_exact_max'] * MM:.3f} mm"),
            row("P4 F6", "carriage share of the tool orientation error (mean)", 0.8, o["exact"]["carriage_share_of_mean"],
                "", f"mean {o['exact']['robot']['mean'] * DEG:.3f} deg (carriage {o['exact']['carriage']['mean'] * DEG:.3f}, "
                f"hexapod {o['exact']['hexapod']['mean'] * DEG:.3f}): in orientation the hexapod's leg offsets weigh "
                "as much as the carriage")]
    return rows


def std_ratio_rows(sr: dict) -> list[dict]:
    """:func:`iwr_calib.thesis.explain.std_ratios` as rows (tables "3/5" and "4/5")."""
    t54, t53, t53p = sr["table5_over_table4"], sr["table5_over_table3"], sr["table5_over_table3_with_publication6"]
    return [row("4/5", "thesis std: Table 5 (noise) / Table 4 (no noise), both dh36", None, round(t54["median"], 2), "",
                f"one factor on all {t54['n']} rows printed in both ({t54['min']:.1f}-{t54['max']:.1f}; "
                f"{sr['table5_over_table4_with_publication6']['n']} with Publication 6's two exponents): the printed "
                "deviations do depend on the noise"),
            row("3/5", "thesis std: Table 5 (dh36, noise) / Table 3 (dh54, no noise)", None,
                [round(t53["min"], 2), round(t53["max"], 2)], "",
                f"different models: from {t53['min']:.2f} to {t53['max']:.2f} over the {t53['n']} identifiable DH rows "
                f"of the thesis' Table 3 text ({t53p['min']:.2f}-{t53p['max']:.2f} over {t53p['n']} rows with "
                "Publication 6's full Table 3)")]


def inconsistency_rows(ch6: dict, alpha: dict, count: dict, offset: dict) -> list[dict]:
    """:mod:`iwr_calib.thesis.inconsistencies` as rows (tables "Ch. 6", "1/4/5", "3.2.2", "13/14")."""
    po, dh, full = count["poe60"], count["dh54"], count["full"]
    return [row("Ch. 6", "after calibration (Sec. 5.3): orientation error", ch6["claimed_rot_rad"] * DEG,
                ch6["table15_rot_rms_rad"] * DEG, "deg",
                f"thesis inconsistency: Ch. 6 says 0.3 deg; its Table 15 (vs Table 12) gives "
                f"{ch6['table15_rot_rms_rad'] * DEG:.3f} deg RMS, {ch6['table15_rot_max_rad'] * DEG:.3f} deg max"),
            row("Ch. 6", "after calibration (Sec. 5.3): position error", ch6["claimed_pos_m"] * MM,
                ch6["table15_pos_rms_m"] * MM, "mm",
                f"thesis inconsistency: Ch. 6 says 0.12 mm; its Table 15 gives {ch6['table15_pos_rms_m'] * MM:.3f} mm "
                f"RMS, {ch6['table15_pos_max_m'] * MM:.3f} mm max"),
            row("1/4/5", "nominal alpha1, alpha4 of Tables 4-5 against Table 1", None,
                alpha["H_position_difference_max_m"] * MM, "mm",
                "thesis inconsistency: Tables 4-5 (and Publication 6) print -90/+90 deg, Table 1 +pi/2/-pi/2: "
                f"another carriage (its hexapod base H lies up to {alpha['H_position_difference_max_m'] * MM:.0f} mm "
                f"and {alpha['H_rotation_difference_max_rad'] * DEG:.0f} deg away); we use Table 1's"),
            row("3.2.2", "independent identifiable carriage parameters (POE, He's 6r + 3t + 6)", 18, po["identifiable"],
                "count", f"poe60 on random full poses: {po['identifiable']} of its {po['carriage']} twist components; the "
                f"{len(po['lost'])} lost are the twists' normalisations ({', '.join(po['lost'])}): 4r + 2t; dh54: "
                f"{dh['identifiable']} of 12 (link 4's {len(dh['lost'])} go into the A_i); full: {full['identifiable']} "
                f"of its {full['carriage']} chain parameters, the base's 6 included"),
            row("13/14", "Solidworks: our frame minus the thesis' 'before' frame (x, y, z)", None,
                [round(v * MM, 3) for v in offset["difference_m"]], "mm",
                f"x = {offset['x_m'] * MM:.2f} mm is the thesis' deliberate 1 mm assembly error of q2 (Sec. 5.3; a "
                "constant offset after a prismatic joint cannot be told from the frame): a robot error the thesis' "
                f"'before' contains; the rest ({offset['rest_norm_m'] * MM:.2f} mm) is where its nominal frame differs "
                f"from the CAD model's; {offset['norm_m'] * MM:.2f} mm in all")]
