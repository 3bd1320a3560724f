"""The serial default ``--prior cv`` (issue 13, real data): per-group prior scales by cross-validation.

* on clean simulated data the cross-validation keeps no prior: the default calibration *is* the
  ``--prior none`` least-squares fit (same parameters), and CAL.json says what was chosen;
* the linearised cross-validation error agrees with the nonlinear K-fold refits of
  :func:`cross_validate_prior` (every fold refitted from scratch) on the same folds;
* on FIGAROH's real TIAGo data (committed), the default's pooled held-out error over three fixed
  70/30 splits is below a bound taken from the measurement in benchmarks/serial_figaroh.md, and
  below the no-prior fit's on the same splits.
"""

from __future__ import annotations

import csv
import html
import json
import re
from pathlib import Path

import numpy as np
import pytest

from iwr_calib.calibrate.objectives import Noise
from iwr_calib.serial.csvdata import write_serial_csv
from iwr_calib.serial.load import load_serial
from iwr_calib.serial.simulate import simulate_serial

pytest.importorskip("example_robot_data")

from cli_run import ok  # noqa: E402  (the CLI helper of the tests)

DATA = Path(__file__).resolve().parents[1] / "data" / "figaroh"


def test_default_cross_validates_and_keeps_no_prior_on_clean_data(tmp_path, capsys):
    robot = load_serial("ur5")
    noise = Noise(position=20e-6, rotation=40e-6)
    ex = simulate_serial(robot, n_identification=40, n_validation=5, noise=noise, seed=3)
    write_serial_csv(tmp_path / "id.csv", robot, ex.q_id, ex.T_id[:, None, :3, 3], ex.T_id[:, None, :3, :3])
    out = ok(capsys, "calibrate", tmp_path / "id.csv", "--robot", "ur5", "--noise", "20e-6,40e-6",
             "--out", tmp_path / "default.json")
    assert "prior: none (chosen by 5-fold cross-validation" in out
    ok(capsys, "calibrate", tmp_path / "id.csv", "--robot", "ur5", "--noise", "20e-6,40e-6", "--prior", "none",
       "--out", tmp_path / "none.json")
    d = json.loads((tmp_path / "default.json").read_text())
    n = json.loads((tmp_path / "none.json").read_text())
    pr = d["prior"]
    assert d["method"] == "lm" and n["prior"] is None
    assert pr["selected_by"] == "cross-validation" and pr["scale"] is None and pr["std"] == {}
    assert pr["scales"] == {"translation": None, "rotation": None, "offset": None}
    cv = pr["cross_validation"]
    assert cv["folds"] == 5 and pr["cv_rms_m"] == cv["rms_m_chosen"] == cv["rms_m_none"]
    # no candidate beat "no prior" by the 1 % the default asks for
    assert min(cv["rms_m"].values()) > (1 - cv["min_gain"]) * cv["rms_m_none"]
    assert [p["value"] for p in d["parameters"]] == [p["value"] for p in n["parameters"]]


def test_linearised_cross_validation_matches_nonlinear_refits():
    from iwr_calib.serial.priors import cross_validate_prior, cross_validate_prior_groups

    robot = load_serial("ur5")
    noise = Noise(position=2e-4, rotation=1.0)
    ex = simulate_serial(robot, n_identification=30, n_validation=5, noise=noise, seed=4)
    p = ex.T_id[:, None, :3, 3]
    kw = dict(noise=noise, reject_outliers=False)
    scales = (0.3, 1.0, 3.0)
    lin = cross_validate_prior_groups(robot, ex.q_id, p, scales=scales, folds=3, seed=1, **kw)
    ref = cross_validate_prior(robot, ex.q_id, p, scales=scales, folds=3, seed=1, **kw)
    for key in ("0.3", "1.0", "3.0"):
        np.testing.assert_allclose(lin["rms_m"][key], ref["rms_m"][key], rtol=5e-4)
    assert lin["rms_m_chosen"] <= min(lin["rms_m"].values())


def _splits(n: int, k: int, seed: int = 0):
    """The benchmark's 70/30 splits (benchmarks/serial_figaroh.py)."""
    rng = np.random.default_rng(seed)
    for _ in range(k):
        perm = rng.permutation(n)
        yield np.sort(perm[:int(round(0.7 * n))]), np.sort(perm[int(round(0.7 * n)):])


#: Measured (benchmarks/serial_figaroh.md): on these three splits the default 4.23 mm, no prior 5.98 mm;
#: over 20 splits the default 3.92 mm, FIGAROH 1.0.2 with its example settings 4.87 mm
#: (its map_cv 4.20 mm).  The bound
#: leaves 6 % for platform differences in the cross-validation's choice.
TIAGO_BOUND_MM = 4.5


def test_tiago_default_beats_bound_on_fixed_splits(tmp_path, capsys):
    with open(DATA / "tiago_marker1.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], rows[1:]
    sq = {"default": [], "none": []}
    for s, (train, test) in enumerate(_splits(len(body), 3)):
        for name, idx in (("train", train), ("test", test)):
            with open(tmp_path / f"{name}{s}.csv", "w", newline="") as fh:
                csv.writer(fh).writerows([head] + [body[i] for i in idx])
        for prior in sq:
            cal = tmp_path / f"{prior}{s}.json"
            extra = [] if prior == "default" else ["--prior", "none"]
            ok(capsys, "calibrate", tmp_path / f"train{s}.csv", "--robot", "tiago", "--tip", "wrist_ft_tool_link",
               "--targets", DATA / "tiago_marker1_targets.yaml", "--noise", "1e-3", "--out", cal, *extra)
            res = json.loads(ok(capsys, "validate", tmp_path / f"test{s}.csv", "--calibration", cal, "--json"))
            sq[prior].append(res["after"]["pos_rms_m"] ** 2 * len(test))
            if prior == "default":
                pr = json.loads(cal.read_text())["prior"]
                assert pr["selected_by"] == "cross-validation" and any(v is not None for v in pr["scales"].values())
            if prior == "default" and s == 0:      # the report says which prior and its cross-validated error
                from iwr_calib.present.report import write_report
                from iwr_calib.serial.report import prior_words

                text = html.unescape(write_report(cal, out_dir=tmp_path / "rep", view=False).read_text())
                sec = re.search(r'<section id="prior">(.*?)</section>', text, re.S).group(1)
                assert prior_words(pr) in sec and "cross-validation" in prior_words(pr)
                assert f"{pr['cv_rms_m'] * 1e3:.4f}" in sec
    n_test = 3 * (len(body) - int(round(0.7 * len(body))))
    pooled = {k: np.sqrt(sum(v) / n_test) * 1e3 for k, v in sq.items()}
    assert pooled["default"] < TIAGO_BOUND_MM < pooled["none"], pooled


def test_grouped_prior_std_is_1_mm_or_mrad_times_the_groups_scale():
    """Default std 1 mm (placement translations), 1 mrad (placement rotations, revolute offsets),
    times each group's scale; base and target parameters get none (inf)."""
    from iwr_calib.serial.load import example_robot_urdf, load_serial
    from iwr_calib.serial.priors import default_prior_std, grouped_prior_std

    pytest.importorskip("example_robot_data")
    robot = load_serial(str(example_robot_urdf("ur5")), "tool0")
    got = grouped_prior_std(robot, {"translation": 2.0, "rotation": 0.5, "offset": np.inf})
    plain = default_prior_std(robot, 3.0)
    seen = set()
    for i, p in enumerate(robot.parameters):
        if p.element not in robot.joint_names:                  # base, targets
            assert got[i] == np.inf and plain[i] == np.inf, p
            continue
        group = "offset" if p.kind == "offset" else "rotation" if p.axis.startswith("r") else "translation"
        seen.add(group)
        want = {"translation": 2e-3, "rotation": 0.5e-3, "offset": np.inf}[group]
        assert got[i] == pytest.approx(want, rel=1e-12), p
        assert plain[i] == pytest.approx(3e-3, rel=1e-12), p
    assert seen == {"translation", "rotation", "offset"}
