"""``iwr-calib thesis``: the thesis' tables side by side; the numbers the README/docs quote
(``docs/thesis_numbers.json``, regenerate with ``iwr-calib thesis --json --quick > docs/thesis_numbers.json``)."""

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

NUMBERS = Path(__file__).resolve().parents[1] / "docs" / "thesis_numbers.json"
DOCS = NUMBERS.parent / "thesis.md"


@pytest.fixture(scope="module")
def result():
    from iwr_calib.cli.app import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["thesis", "--json", "--quick"]) == 0
    return json.loads(buf.getvalue())


def test_quoted_numbers_match_the_code(result):
    """Fails when a number quoted from docs/thesis_numbers.json no longer matches what the code produces."""
    committed = json.loads(NUMBERS.read_text())["numbers"]
    assert set(committed) == set(result["numbers"])
    for key, want in committed.items():
        np.testing.assert_allclose(result["numbers"][key], want, rtol=1e-3, atol=1e-9, err_msg=key)
    # the figures the README quotes, at their printed precision
    n = result["numbers"]
    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    docs = " ".join(DOCS.read_text().split())
    mm = {k: v * 1e3 for k, v in n.items() if isinstance(v, float)}
    for row in (f"| {mm['table9_preset_before_nominal_pos_rms_m']:.1f} | {mm['table9_preset_before_nominal_pos_thesis_m']:.2f} "
                "| 0.3604 |",
                f"| {mm['table9_preset_before_registered_pos_rms_m']:.1f} | "
                f"{result['table9']['settings']['preset']['before_registered']['pos_thesis_m'] * 1e3:.2f} | - |",
                f"| {mm['table9_preset_after_pos_rms_m']:.4f} | {mm['table9_preset_after_pos_rms_m'] / 5:.5f} | 0.001 |",
                f'our "before" is {mm["table9_random_before_nominal_pos_thesis_m"]:.2f} mm and our "after" '
                f'{mm["table9_random_after_pos_thesis_m"]:.4f} mm',
                f"the after RMS is {mm['table9_preset_after_vs_measured_pos_rms_m']:.4f} mm",
                "(" + ", ".join(f"{v * 1e3:.2f}" for v in n["solidworks_frame_offset_m"]) + ") mm",
                f"{mm['solidworks_after_legs_rms_m']:.3f} mm rms", f"{mm['solidworks_noise_floor_legs_rms_m']:.4f} mm",
                f"its Table 14 (to {mm['solidworks_thesis_frame_d_b_rms_m']:.4f} mm), that frame gives ours "
                f"{mm['solidworks_before_thesis_frame_legs_rms_m']:.4f} mm; registered, "
                f"{mm['solidworks_before_registered_legs_rms_m']:.4f} mm",
                f"times {n['thesis_std_scale_length']:.4f}", f"at up to {mm['table2_legs_max_m']:.0f} mm",
                f"shrink {n['table5_std_length_ratio']:.1f}x",
                "{} are unidentifiable on those data, {} sit on the bound of the thesis' +/-0.5 DE box and {} more".format(
                    n["table13_counts"][3], n["table13_counts"][2], n["table13_counts"][1])):
        assert row in readme, row
    for row in (f"| {mm['table9_preset_before_nominal_pos_rms_m']:.2f} | {mm['table9_preset_before_nominal_pos_thesis_m']:.3f} |",
                f"| {mm['table9_preset_before_registered_pos_rms_m']:.2f} |",
                f"| {mm['table9_random_before_nominal_pos_rms_m']:.3f} | {mm['table9_random_before_nominal_pos_thesis_m']:.4f} | "
                f"{mm['table9_random_before_nominal_pos_max_m']:.3f} |",
                f"The {mm['table9_preset_before_registered_pos_rms_m']:.1f} mm of the demo",
                f"gives {mm['table9_preset_before_nominal_pos_rms_m']:.1f} mm",
                f'"before" is {mm["table9_random_before_nominal_pos_thesis_m"]:.2f} mm'):
        assert row in docs, row


def test_table9_two_definitions_differ_by_sqrt_n(result):
    """sqrt(sum e^2)/N = RMS/sqrt(N) exactly (both computed from the per-pose errors independently)."""
    for setting in result["table9"]["settings"].values():
        for col in ("before_nominal", "before_registered", "after", "after_vs_measured"):
            d = setting[col]
            assert d["n_poses"] == 25
            assert d["pos_thesis_m"] * math.sqrt(25) == pytest.approx(d["pos_rms_m"], rel=1e-12)
            assert d["rot_thesis_rad"] * math.sqrt(25) == pytest.approx(d["rot_rms_rad"], rel=1e-12)
            # and a max is between sqrt(sum)/N * sqrt(N) and * N
            assert d["pos_rms_m"] <= d["pos_max_m"] <= d["pos_thesis_m"] * 25 * (1 + 1e-12)
    assert setting["n_identification"] == 50


def test_thesis_table9_is_no_true_rms(result):
    """Closed form: 3.797 mm max over 25 poses needs a true RMS >= 0.7594 mm > 0.3604 printed; sqrt(sum)/N
    (max/25 .. max/5) and the mean |e| (max/25 .. max) both allow every printed pair (issue 28: say both)."""
    c = result["table9"]["thesis_consistency"]["pos_before"]
    assert c["least_true_rms"] == pytest.approx(3.797e-3 / 5)
    assert not c["true_rms_possible"] and c["sqrt_sum_over_n_possible"] and c["mean_abs_possible"]
    for k in ("pos_after", "rot_before", "rot_after"):
        assert result["table9"]["thesis_consistency"][k]["sqrt_sum_over_n_possible"]
        assert result["table9"]["thesis_consistency"][k]["mean_abs_possible"]
    # the mean of the per-pose errors is computed independently: between max/N and the true RMS
    for setting in result["table9"]["settings"].values():
        d = setting["after"]
        assert d["pos_max_m"] / 25 <= d["pos_mean_m"] <= d["pos_rms_m"]


def test_rows_cover_the_tables_and_state_reasons(result):
    tables = {t for r in result["rows"] for t in r["table"].split("/")}
    assert {str(k) for k in range(1, 16)} <= tables
    assert all(r["reason"] for r in result["rows"])
    box = [r for r in result["rows"] if r["item"].startswith("preset errors outside")]
    assert [r["ours"] for r in box] == [0, 0]
    # independent: Table 7's twist tilts are sin(0.02) (unitless) in a +/-0.5 box, and the largest
    # poe60 error is leg 1's offset -0.3794 mm in a +/-0.5 mm box
    assert max(r["largest_fraction"] for r in box if "poe60" in r["item"]) == pytest.approx(0.3794 / 0.5, rel=1e-9)
    for r in result["rows"]:
        if r["thesis"] is not None and isinstance(r["ours"], float):
            assert r["difference"] == pytest.approx(r["ours"] - r["thesis"])


def test_de_thesis_preset_strategy_and_stop_rule():
    """rand-to-best/1 of Storn's code is x + F(best - x) + F(r1 - r2): scipy's currenttobest1bin; SS < 1e-23 mm^2."""
    from iwr_calib.calibrate.de import THESIS_STOP_SS, DEOptions
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.iwr.simulation import simulate
    from iwr_calib.model.robot import load_robot

    o = DEOptions.thesis()
    assert (o.strategy, o.mutation, o.recombination, o.population, o.maxiter) == ("currenttobest1bin", 0.75, 0.95,
                                                                                 600, 40000)
    assert o.stop_ss == THESIS_STOP_SS == pytest.approx(1e-29)
    robot = load_robot("iwr")
    ex = simulate(robot, model="poe60", errors="thesis", n_identification=12, n_validation=1, noise=None, seed=2)
    seen = []
    opts = DEOptions(strategy="currenttobest1bin", population=20, maxiter=30, bound=1.0, seed=1, whiten=True)

    def run(stop):
        seen.clear()
        opts.stop_ss = stop
        calibrate(robot, ex.identification, model="poe60", method="de", de=opts, register=False,
                  reject_outliers=False, progress=lambda g, n, f: seen.append(f))
        return list(seen)

    free = run(None)
    assert len(free) == 30
    # stop as soon as the thesis' SS (m^2) = weighted cost * sigma_leg^2 falls below the threshold
    from iwr_calib.calibrate.objectives import LASER_TRACKER
    ss = np.array(free) * LASER_TRACKER.leg ** 2
    threshold = float(ss[4]) * (1 + 1e-9)
    stopped = run(threshold)
    assert len(stopped) == int(np.argmax(ss < threshold)) + 1 <= 5


def test_figure11_is_the_thesis_experiment(tmp_path, result):
    """Figure 11 as the thesis made it: dh54, five sets of 15 consecutive poses (1-15, 16-30, ...); LM on
    noise-free data reaches SS ~ 1e-24 mm^2 in each (the double-precision floor of 90 leg residuals of
    ~0.5 m: 90 * (1e-16 m)^2 = 9e-31 m^2 order); the command's rows are that computation."""
    from iwr_calib.thesis.figures import _plot11, figure11

    f = figure11(generations=3, population=20)
    subs = f["subsets"]
    assert f["model"] == "dh54"
    assert [s["poses"] for s in subs] == [list(range(15 * k + 1, 15 * k + 16)) for k in range(5)]
    for s in subs:
        assert s["lm_ss_mm2"] < 1e-20 and len(s["de_ss_mm2"]) == 3
        assert s["de_ss_mm2"][-1] <= s["de_ss_mm2"][0]             # DE keeps its best
    _plot11(f, tmp_path / "f11.png")
    assert (tmp_path / "f11.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    full = result["figure11"]
    assert full["generations"] == 120 and full["population"] == 60
    for a, b in zip(full["subsets"], subs):                         # the same poses and the same LM optimum
        assert a["poses"] == b["poses"] and a["lm_ss_mm2"] < 1e-20
    rows = [r for r in result["rows"] if r["table"] == "Fig. 11"]
    assert [r["de_ss_mm2"] for r in rows] == [s["de_ss_mm2"][-1] for s in full["subsets"]]


def test_table13_side_by_side_names_the_identifiable_directions(result):
    """Table 13: 60 rows, statuses from the data (q1, q3 never move) and the thesis' own box (+/-0.5)."""
    from iwr_calib.thesis.solidworks import load_solidworks
    from iwr_calib.thesis.table13 import THESIS_TABLE13

    t13 = result["table13"]
    rows = t13["rows"]
    assert [r["no"] for r in rows] == list(range(1, 61)) and t13["n_parameters"] == 60
    data = load_solidworks()
    ident = data.extra["set"] == "identification"
    still = [k + 1 for k in range(4) if np.ptp(data.q[ident, k]) == 0]
    assert still == [1, 3]                      # the Solidworks readings never move q1 and q3
    by_no = {r["no"]: r for r in rows}
    # every component of v1 (rows 1-3) and of the q3 twist (7-12) is unidentifiable; plus the three
    # normalisation directions v2z (6), w4x (13, with v4y/v4z) and v4x (16): 12 lost, rank 48
    assert sorted(n for n, r in by_no.items() if r["status"] == "unidentifiable") == [1, 2, 3, 6, 7, 8, 9, 10, 11, 12,
                                                                                       13, 16]
    assert t13["rank"] == 60 - 12
    # at the thesis' DE box: exactly the printed rows whose |identified - nominal| is 0.5
    boxed = sorted(no for no, _, nom, idv in THESIS_TABLE13 if abs(abs(idv - nom) - 0.5) < 1e-9 and no not in (13,))
    assert sorted(n for n, r in by_no.items() if r["status"] == "at box") == boxed and len(boxed) == 16
    assert sum(t13["counts"].values()) == 60
    # leg numbering: Table 8's a53 is our A1 (CAD (85, 320.23) mm), a51 our A5, bt1 our B5, dd3 our l1
    assert (by_no[25]["ours_parameter"], by_no[19]["ours_parameter"], by_no[37]["ours_parameter"],
            by_no[57]["ours_parameter"]) == ("A1.point.x", "A5.point.x", "B5.point.x", "l1.offset")
    assert by_no[25]["cad_nominal"] == pytest.approx(85.0) and by_no[26]["cad_nominal"] == pytest.approx(320.23)
    assert t13["thesis_axis_norms"]["v1"] == pytest.approx(math.sqrt(0.6043**2 + 0.3021**2 + 0.333**2))
    for r in rows:
        assert r["difference"] == pytest.approx(r["ours"] - r["thesis_compared"])
        if r["status"] == "unidentifiable":           # held at the nominal
            assert r["ours"] == pytest.approx(r["cad_nominal"], abs=1e-9)


def test_thesis_nominal_frame_reproduces_its_before(result):
    """The frame fitted to Table 14's 'before' legs reproduces them at the wire-rounding floor, and the nominal
    robot in it gives the thesis' own 'before' (Table 14: 0.8778 mm leg RMS, Table 15: 1.508 mm position RMS)."""
    f = result["solidworks_thesis_frame"]
    assert f["d_b_rms_m"] < 2 * 1.55e-5                      # 2x the noise floor of the 0.01 mm wire rounding
    assert f["before"]["legs_rms_m"] == pytest.approx(0.8778e-3, rel=0.01)
    assert f["before"]["pos_rms_m"] == pytest.approx(1.5077e-3, rel=0.03)
    reg = result["numbers"]["solidworks_before_registered_legs_rms_m"]
    assert reg < f["before"]["legs_rms_m"] / 50              # registered: the frame offset is not a robot error



def test_docs_quote_the_numbers_the_code_prints(result):
    """docs/thesis.md's Solidworks and Table 13 figures, formatted from the code's numbers, appear verbatim."""
    n = result["numbers"]
    text = " ".join(DOCS.read_text().split())
    mm = [("solidworks_thesis_frame_d_b_rms_m", ".4f"), ("solidworks_before_thesis_frame_legs_rms_m", ".4f"),
          ("solidworks_before_thesis_frame_pos_rms_m", ".3f"), ("solidworks_before_registered_legs_rms_m", ".4f"),
          ("solidworks_before_registered_pos_rms_m", ".4f")]
    for key, fmt in mm:
        assert format(n[key] * 1e3, fmt) in text, key
    frame = "(" + ", ".join(f"{v * 1e3:.3f}" for v in n["solidworks_thesis_frame_xyz_m"]) + ") mm"
    assert frame in text
    for key, scale, fmt in (("table2_legs_max_m", 1e3, ".0f"), ("table2_legs_in_stroke", 1, "d"),
                            ("table5_std_length_ratio", 1, ".1f"), ("table8_std_length_ratio", 1, ".1f"),
                            ("table5_err_length_table2_poses_m", 1e3, ".4f"), ("table5_err_length_ours_m", 1e3, ".3f"),
                            ("table8_err_hexapod_table2_poses_m", 1e3, ".4f"), ("table8_err_hexapod_ours_m", 1e3, ".3f"),
                            ("thesis_std_scale_length", 1, ".4f"), ("thesis_std_scale_angle", 1, ".4f"),
                            ("table5_std_angle_ratio", 1, ".1f"), ("table5_thesis_err_length_m", 1e3, ".4f"),
                            ("table8_thesis_err_hexapod_m", 1e3, ".4f")):
        assert format(n[key] * scale if scale != 1 else n[key], fmt) in text, key
    lo, hi = n["table5_ours_legs_range_m"]
    assert f"legs {lo * 1e3:.0f}-{hi * 1e3:.0f} mm" in text
    ident, outside, box, lost = n["table13_counts"]
    for phrase in (f"unidentifiable ({lost})", f"at box ({box})", f"outside box ({outside})",
                   f"identifiable ({ident})", f"rank {n['table13_rank']} of 60"):
        assert phrase in text, phrase


def test_explanations_tables_2_3_5_8(result):
    """Table 2's printed poses are unreachable and spread widely; on them the length errors of Tables 5 and 8 drop
    to the thesis' level; the thesis' std share one scale factor for lengths and angles (no unit slip)."""
    ex = result["explanations"]
    t2 = ex["table2_legs"]
    assert (t2["n_poses"], t2["n_legs"]) == (38, 228) and t2["poses_all_in_stroke"] == 0
    assert t2["max_m"] > 1.5 and t2["in_stroke"] < 30            # legs far outside the 0.35-0.6 m stroke
    # Table 5's own RMS length error (posterior mean - assumed), as notebook 03 computes it
    assert ex["table5_thesis"]["err_length_m"] == pytest.approx(2.5126e-6, rel=1e-3)   # notebook 03: 2.51e-03 mm
    for t in (ex["table5"], ex["table8"]):
        assert t["std_length_ratio"] > 5                        # Table 2's poses determine lengths much better
        assert t["table2"]["err_length_m"] < t["ours"]["err_length_m"] / 3
    assert ex["table8"]["table2"]["err_hexapod_m"] < 2 * ex["table8_thesis_err_hexapod_m"]
    sc = ex["sd_scale"]
    assert sc["m_median"] == pytest.approx(sc["rad_median"], rel=0.1) and sc["rad_median"] < 0.02
    # Tables 3 (dh54) and 5 (dh36) are different models: their std ratios spread (issue 28: 0.41-8.56); the
    # like-for-like Table 4 (dh36, no noise) is Table 5 / 10.0 on all 34 rows printed in both (9.6-10.4)
    sr = ex["std_ratios"]
    t53, t54 = sr["table5_over_table3"], sr["table5_over_table4"]
    assert (t53["n"], round(t53["min"], 2), round(t53["max"], 2)) == (7, 0.41, 8.56)
    assert (t54["n"], round(t54["median"], 1), round(t54["min"], 1), round(t54["max"], 1)) == (34, 10.0, 9.6, 10.4)
    assert sr["table5_over_table4_with_publication6"]["n"] == 36


def test_figure18_is_table5s_posterior_with_its_four_parameters():
    """Figure 18 is the dh36 posterior with noise (Table 5); its panels are da4, dtheta4, db1x, db6z, whose
    true values are Table 5's assumed errors (-0.4451 mm, 0.0345 deg, 0.0581 mm, -0.0736 mm)."""
    from iwr_calib.thesis.figures import FIGURE18_PARAMETERS, figure18

    post, truth, f18 = figure18(n_samples=2000, n_chains=4, n_poses=20)
    assert post.n_params == 36 and truth.shape == (36,)
    got = [truth[post.index(n)] for n in FIGURE18_PARAMETERS]
    np.testing.assert_allclose(got, [-0.4451e-3, math.radians(0.0345), 0.0581e-3, -0.0736e-3], rtol=1e-9)
    assert f18["n_samples"] == 2000 and f18["max_rhat"] > 1.0 and f18["min_ess"] > 0


# The catalog lists every table of the thesis and of the publications (the thesis text's captions)
EXPECTED_TABLES = {"thesis": [str(k) for k in range(1, 16)], "P1": ["1", "2", "3"], "P2": ["1"], "P3": ["1"],
                   "P4": ["1", "Figs. 5-6"], "P5": ["1"], "P6": ["1", "2", "3"], "P7": ["I", "II", "III"]}


def test_catalog_lists_every_table_with_a_status(result):
    from iwr_calib.thesis.catalog import STATUSES

    cat = result["catalog"]
    got: dict = {}
    for e in cat:
        got.setdefault(e["source"], []).append(e["table"])
        assert e["status"] in STATUSES and e["why"]
    assert got == EXPECTED_TABLES
    labels = {r["table"] for r in result["rows"]}
    for e in cat:                                      # every row label it points to exists
        assert set(e["rows"]) <= labels, (e["source"], e["table"], set(e["rows"]) - labels)


def test_catalog_against_the_thesis_text():
    """Where the thesis text is available, its table captions are exactly the catalog's (thesis and P1-P7)."""
    import re

    seed = Path("/work/shared/seeds/000_10320e037574aad4.txt")
    if not seed.is_file():
        pytest.skip("the thesis text is not on this machine")
    text = seed.read_text(encoding="utf-8")
    part2 = text.index("PART II: PUBLICATIONS")
    thesis = sorted({int(m) for m in re.findall(r"^Table (\d+)\. ", text[:part2], flags=re.M)})
    assert [str(k) for k in thesis] == EXPECTED_TABLES["thesis"]


def test_publication7_table_I_is_the_cad_robot():
    """P7 Table I: P3 = (0, 0, -628), P4 = (0, -313, -376), l3 = 252, l5 = 116.84, l6 = 259.93 mm (the catalog's claim)."""
    from iwr_calib.calibrate.thesis_models import poe_reference
    from iwr_calib.model.robot import load_robot

    g = load_robot("iwr").geometry
    _, frames, G0 = poe_reference(g)
    np.testing.assert_allclose(frames[2][:3, 3] * 1e3, [0, 0, -628], atol=0.8)
    np.testing.assert_allclose(frames[3][:3, 3] * 1e3, [0, -313, -376], atol=0.8)
    assert (frames[3][:3, 3] - frames[2][:3, 3])[2] * 1e3 == pytest.approx(252, abs=1e-9)
    assert g.tip[2, 3] * 1e3 == pytest.approx(116.84, abs=1e-9) and -G0[2, 3] * 1e3 == pytest.approx(259.93, abs=0.02)


def test_second_pass_rows(result):
    """The first-order model, the publications, the error budget and the thesis' inconsistencies are rows with
    their numbers (the values are asserted against independent computations in their own test files)."""
    n = result["numbers"]
    labels = [r["table"] for r in result["rows"]]
    for label in ("3.1.2", "3.2.2", "Ch. 6", "1/4/5", "13/14", "P1 T2/3", "P2 T1", "P4 F5", "P4 F6", "P6 T1", "4/5"):
        assert label in labels, label
    assert n["exact_da4_break_max_m"] < 1e-14 < 1e-7 < n["first_order_da4_break_max_m"]
    assert abs(n["first_order_exact_robot_da4_error_m"]) > 1e-3 and n["first_order_own_data_link4_error_max"] < 1e-12
    assert n["carriage_identifiable_poe60"] == 12 and n["carriage_identifiable_dh54"] == 8
    # Ch. 6 against Table 15 (its 'after' against Table 12): 0.128 deg RMS, 0.573 deg max, 0.23 mm RMS
    assert (round(math.degrees(n["ch6_table15_rot_rms_rad"]), 3), round(math.degrees(n["ch6_table15_rot_max_rad"]), 3),
            round(n["ch6_table15_pos_rms_m"] * 1e3, 2)) == (0.128, 0.573, 0.23)
    # the Solidworks frame offset: its x part is the thesis' 1 mm assembly error of q2
    assert n["solidworks_frame_difference_m"][0] == pytest.approx(-1.04e-3, abs=0.01e-3)
    assert n["solidworks_frame_difference_norm_m"] == pytest.approx(1.48e-3, abs=0.01e-3)
    assert n["budget_position_max_m"] < 10e-3 and n["budget_carriage_share_position"] > 0.8
    c = result["table9"]["thesis_consistency"]
    assert all(c[k]["mean_abs_possible"] and c[k]["sqrt_sum_over_n_possible"] for k in c)


def test_second_pass_quotes_in_docs(result):
    """docs/thesis.md's figures of the second pass (Figure 11, the first-order model, the publications, the error
    budget, the std ratios, the inconsistencies), formatted from the code's numbers, appear verbatim."""
    n = result["numbers"]
    text = " ".join(DOCS.read_text().split())
    lm, de = n["figure11_lm_ss_mm2"], n["figure11_de_ss_mm2"]
    d = [v * 1e3 for v in n["solidworks_frame_difference_m"]]
    t54, t53 = n["table5_over_table4_std"], n["table5_over_table3_std"]
    t9 = result["table9"]["settings"]
    phrases = [
        f"SS of {min(lm):.1e} to {max(lm):.1e} mm^2", f"end at {min(de):.1f} to {max(de):.1f} mm^2",
        "(" + ", ".join(f"{v:.3f}" for v in d) + ") mm", f"the {n['solidworks_frame_difference_norm_m'] * 1e3:.2f} mm offset",
        f"Its x part, {-d[0]:.2f} mm", f"the rest, {math.hypot(d[1], d[2]):.2f} mm in y and z",
        f"from {t53[0]:.2f} to {t53[1]:.2f} over the {t53[2]} identifiable DH rows",
        f"{t54[0]:.1f} times ({t54[1]:.1f}-{t54[2]:.1f}) on all {t54[3]} rows",
        f"changes the exact legs by {n['exact_da4_break_max_m']:.1e} m",
        f"first-order legs by {n['first_order_da4_break_max_m']:.1e} m max ({n['first_order_da4_break_rms_m']:.1e} m rms)",
        "link 4's to below 1e-12", f"da4 to {n['publication1_da4_error_m']:.1e} m",
        f"{n['first_order_model_error_preset_max_m']:.1e} m max and {n['first_order_model_error_preset_rms_m']:.1e} m rms",
        f"leaves {n['first_order_exact_robot_legs_rms_m']:.1e} m rms of model error",
        f"da4 off by {n['first_order_exact_robot_da4_error_m'] * 1e3:.2f} mm and dd4 by "
        f"{n['first_order_exact_robot_dd4_error_m'] * 1e3:.2f} mm",
        f"correlate at {n['publication2_rho_a4_a1x']:.3f}", f"by up to {n['publication2_vs_6_null_group_max_mm']:.1g} mm",
        f"agree to {n['publication2_vs_6_other_max_mm']:.0e} mm",
        f"give {n['budget_carriage_share_position']:.3f} of the whole robot's mean position error "
        f"({n['budget_carriage_share_position_variance']:.3f} of the variance",
        f"largest position error is {n['budget_position_max_m'] * 1e3:.2f} mm",
        f"differ by at most {n['budget_first_order_vs_exact_max_m'] * 1e3:.3f} mm",
        f"the carriage gives {n['budget_carriage_share_orientation']:.3f} of the mean",
        f"give {math.degrees(n['ch6_table15_rot_rms_rad']):.3f} deg RMS ({math.degrees(n['ch6_table15_rot_max_rad']):.3f} "
        f"deg max) and {n['ch6_table15_pos_rms_m'] * 1e3:.2f} mm RMS",
        f"lies up to {n['alpha_signs_H_position_difference_max_m'] * 1e3:.0f} mm away",
        f"finds {n['carriage_identifiable_poe60']} of its 18 twist components",
        f"carriage errors give {n['carriage_identifiable_dh54']}",
    ]
    for key, name in (("random", "before_nominal"), ("random", "after"), ("preset", "before_nominal"),
                      ("preset", "before_registered"), ("preset", "after")):
        r = t9[key][name]
        fmt = ".3f" if name != "after" and key == "random" else ".2f"
        if name == "after":
            phrases.append(f"| {r['pos_mean_m'] * 1e3:.4f} |")
        else:
            phrases.append(f"| {r['pos_max_m'] * 1e3:{fmt}} | {r['pos_mean_m'] * 1e3:{fmt}} |")
    for ph in phrases:
        assert ph in text, ph


def test_readme_second_pass_quotes(result):
    """The README's thesis/fidelity statements of the second pass, formatted from the code's numbers."""
    n = result["numbers"]
    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    d = n["solidworks_frame_difference_m"]
    for ph in (f"delta a4 to {n['publication1_da4_error_m']:.1e} m",
               f"puts delta a4 off by {n['first_order_exact_robot_da4_error_m'] * 1e3:.2f} mm",
               f"{n['carriage_identifiable_poe60']} of the carriage's 18 twist components",
               f"searches only the {42 + n['carriage_identifiable_poe60']} identifiable of the 60 parameters",
               f'as a mean |e| our "before" is {n["table9_random_before_nominal_pos_mean_m"] * 1e3:.2f} mm',
               f"{n['table5_over_table4_std'][0]:.1f} times those without (Table 4, the same dh36) on all "
               f"{n['table5_over_table4_std'][3]} rows",
               f"{n['solidworks_frame_difference_norm_m'] * 1e3:.2f} mm apart, {-d[0] * 1e3:.2f} mm of it",
               f"Table 15 gives {math.degrees(n['ch6_table15_rot_rms_rad']):.3f} deg and "
               f"{n['ch6_table15_pos_rms_m'] * 1e3:.2f} mm RMS",
               f"the carriage gives {n['budget_carriage_share_position']:.3f} of the mean tool position error",
               f"the largest is {n['budget_position_max_m'] * 1e3:.2f} mm",
               f"to {n['table9_preset_after_pos_rms_m'] * 1e3:.4f} mm RMS with laser-tracker data",
               f"to {n['solidworks_after_pos_rms_m'] * 1e3:.3f} mm RMS with the Solidworks wire data",
               f"the wire rounding alone gives {n['solidworks_noise_floor_pos_rms_m'] * 1e3:.3f} mm",
               f"rho = {n['publication2_rho_a4_a1x']:.3f}"):
        assert ph in readme, ph
