"""Measurement planning for serial robots (issues 13, 17): plans vs random sets, predictions, files, report."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from iwr_calib.calibrate.objectives import LASER_TRACKER
from iwr_calib.cli.app import main
from iwr_calib.errors import DataError, UserError
from iwr_calib.measure.observation import add_noise
from iwr_calib.plan.serial_campaign import plan_serial_poses
from iwr_calib.plan.serial_problem import parse_serial_region, serial_ranges
from iwr_calib.serial.calibration import calibrate_serial
from iwr_calib.serial.load import load_serial
from iwr_calib.serial.simulate import DEFAULT_TRACKER_BASE, random_errors


@pytest.fixture(scope="module")
def ur10():
    return load_serial("ur10")


def _achieved(pb, idx, rng, position_only: bool) -> float:
    """Held-out RMS position error (m) after calibrating a random true robot (0.5 mm / 1 mrad per
    parameter, tracker 2 m away) measured with laser-tracker noise at candidates ``idx``."""
    rob = pb.robot
    truth = rob.perturbed_model(random_errors(rob, rng, 0.5e-3, 1e-3), DEFAULT_TRACKER_BASE)
    q = pb.candidates[idx]
    meas = add_noise(rob.tool_poses(q, model=truth), LASER_TRACKER, rng)
    kw = {"p_meas": meas[:, :3, 3]} if position_only else {"T_meas": meas}
    cal = calibrate_serial(rob, q, reject_outliers=False, **kw)
    assert len(cal.identified) == len(pb.idx)          # the plan's identifiable set is the calibration's
    p_true = rob.tool_poses(pb.heldout, model=truth)[:, :3, 3]
    p_cal = rob.tool_poses(pb.heldout, model=cal.model)[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((p_true - p_cal) ** 2, axis=1))))


def test_serial_plan_beats_random_sets_and_predictions_hold(ur10):
    """UR10, calibrated (library, full model) on the planned poses and on random sets of the same
    size from the same candidates, 2 seeds x (plan + 3 random sets) per case; held-out error
    against the true robot.

    Seen when written: median achieved ratio plan/random 0.89 (N = 15, full poses), 0.85 (N = 30),
    0.78 (N = 15, positions); predicted 0.85, 0.92, 0.72; achieved/predicted rms 1.04 pooled over
    the 24 calibrations (median of the ratios 1.01)."""
    achieved, predicted, ratios, pred_ratios = [], [], {}, {}
    for n, pos in ((15, False), (30, False), (15, True)):
        plan_err, rand_err, pr = [], [], []
        for seed in (0, 1):
            res = plan_serial_poses(ur10, n, candidates=600, heldout=100, seed=seed, curve_points=0, n_random=10,
                                    position_only=pos)
            pb = res.problem
            assert pb.per_pose == (3 if pos else 6) and len(pb.idx) == (25 if pos else 30)
            pr.append(res.predicted_rms_m / res.random_median_m)
            rng = np.random.default_rng(100 + seed)
            a = _achieved(pb, res.chosen, rng, pos)
            plan_err.append(a)
            achieved.append(a)
            predicted.append(res.predicted_rms_m)
            for _ in range(3):
                idx = rng.choice(len(pb.candidates), n, replace=False)
                a = _achieved(pb, idx, rng, pos)
                rand_err.append(a)
                achieved.append(a)
                predicted.append(pb.predicted_rms(idx))
        ratios[(n, pos)] = np.median(plan_err) / np.median(rand_err)
        pred_ratios[(n, pos)] = np.median(pr)
    assert pred_ratios[(15, False)] < 0.92 and pred_ratios[(30, False)] < 0.97 and pred_ratios[(15, True)] < 0.8, \
        pred_ratios
    assert ratios[(15, False)] < 0.97 and ratios[(30, False)] < 0.95 and ratios[(15, True)] < 0.85, ratios
    achieved, predicted = np.array(achieved), np.array(predicted)
    pooled = np.sqrt(np.mean(achieved ** 2) / np.mean(predicted ** 2))
    assert 0.7 < pooled < 1.3, pooled
    assert 0.7 < np.median(achieved / predicted) < 1.3


def test_serial_plan_within_limits_reproducible_and_constrained(ur10):
    res = plan_serial_poses(ur10, 12, candidates=300, heldout=50, seed=7, curve_points=3, n_random=4)
    q = res.readings()
    lo, hi = ur10.limits()
    assert q.shape == (12, 6) and np.all((q >= lo) & (q <= hi))
    # the URDF's +/-2 pi revolute limits are sampled in [-pi, pi]
    assert serial_ranges(ur10)["shoulder_pan_joint"] == (-np.pi, np.pi) and np.ptp(q[:, 0]) > 2.0
    assert np.allclose(res.tip_poses(), ur10.tool_poses(q), atol=0)
    again = plan_serial_poses(ur10, 12, candidates=300, heldout=50, seed=7, curve_points=3, n_random=4)
    assert np.array_equal(again.readings(), q) and again.curve == res.curve
    assert not np.allclose(plan_serial_poses(ur10, 12, candidates=300, heldout=50, seed=8, curve_points=0,
                                             n_random=4).readings(), q)
    sizes = [c["n_poses"] for c in res.curve]
    assert sizes[0] == 5 and 12 in sizes and sizes == sorted(sizes)       # 30 parameters / 6 per pose
    plan_curve = [c["plan_rms_m"] for c in res.curve]
    assert all(a > b for a, b in zip(plan_curve, plan_curve[1:]))
    # the predicted accuracy of a set is the linearised covariance: check it by a direct computation
    pb = res.problem
    J = pb.F[res.chosen].reshape(-1, len(pb.idx))
    cov = np.linalg.inv(J.T @ J)
    G = pb.G.reshape(-1, len(pb.idx))
    assert np.isclose(res.predicted_rms_m, np.sqrt(np.trace(G @ cov @ G.T) / len(pb.heldout)), rtol=1e-9)
    # kept poses, a region, the offsets model
    region = parse_serial_region("shoulder_pan_joint=0.3,elbow_joint=-1:1,wrist_3_joint", ur10)
    assert region == {"shoulder_pan_joint": (0.3, 0.3), "elbow_joint": (-1.0, 1.0), "wrist_3_joint": (0.0, 0.0)}
    more = plan_serial_poses(ur10, 10, candidates=300, heldout=50, seed=2, fixed=q, region=region, curve_points=0,
                             n_random=4, model="offsets")
    r = more.readings()
    assert more.n_fixed == 12 and np.array_equal(r[:12], q) and len(r) == 22
    assert np.all(r[12:, 0] == 0.3) and np.all(np.abs(r[12:, 2]) <= 1) and np.all(r[12:, 5] == 0)
    assert all(p.kind == "offset" or p.element in ("base", "tool") for p in more.problem.parameters)
    with pytest.raises(UserError, match="elbow_joint"):
        parse_serial_region("elbow_joint=4", ur10)
    with pytest.raises(UserError, match="not a moving joint"):
        parse_serial_region("q1=0", ur10)
    with pytest.raises(DataError, match="too few"):
        plan_serial_poses(ur10, 4, candidates=100, heldout=20, curve_points=0)


def test_continuous_joints_are_planned_in_one_turn():
    kinova = load_serial("kinova")
    assert "continuous" in kinova.kinds
    res = plan_serial_poses(kinova, 10, candidates=200, heldout=30, seed=0, curve_points=0, n_random=3)
    q = res.readings()
    cont = np.array([k == "continuous" for k in kinova.kinds])
    assert np.all(np.abs(q[:, cont]) <= np.pi) and np.ptp(q[:, cont]) > 3.0
    lo, hi = kinova.limits()
    assert np.all((q >= lo) & (q <= hi)) and res.predicted_rms_m < res.random_median_m


def _self_contained(page: str) -> None:
    assert page.startswith("<!DOCTYPE html>")
    outer = re.sub(r'srcdoc="[^"]*"', 'srcdoc=""', page)                # the page itself, without the scene
    assert "<script" not in outer.lower() and "<link" not in outer.lower()
    assert not re.search(r"<(?:img|iframe)[^>]+\ssrc\s*=\s*[\"'](?!data:)", outer, re.IGNORECASE)


def test_plan_command_for_a_serial_robot_with_report(tmp_path, capsys):
    out = tmp_path / "plan.csv"
    args = ["plan", "--robot", "ur5", "--poses", "10", "--out", str(out), "--candidates", "200", "--curve-points",
            "3", "--seed", "1", "--report"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "serial robot 'ur5' (tip tool0)" in text and "ratio" in text
    lines = out.read_text().splitlines()
    rob = load_serial("ur5")
    assert lines[0] == ",".join(rob.joint_names) and len(lines) == 11
    d = json.loads((tmp_path / "plan.json").read_text())
    assert d["family"] == "serial" and d["joints"] == rob.joint_names and d["n_identifiable"] == 30
    assert d["predicted_rms_m"] < d["random_rms_m"]["median"] and len(d["curve"]) >= 3
    page = (tmp_path / "plan_report.html").read_text()
    _self_contained(page)
    assert page.count('src="data:image/png;base64,') == 1                       # the curve
    scene = re.search(r'<iframe[^>]*srcdoc="([^"]*)"', page).group(1)
    import html

    scene = html.unescape(scene)
    assert scene.startswith("<") and "planned: 10 tip poses to measure" in scene and "random: 10 random tip" in scene
    assert "robot ur5 at planned pose 1 (skeleton" in scene
    for section in ("summary", "accuracy", "view", "poses", "identifiability", "settings"):
        assert f'<section id="{section}">' in page
    # the plan read back as --fixed (a serial CSV without target columns)
    assert main(["plan", "--robot", "ur5", "--poses", "6", "--out", str(tmp_path / "more.csv"), "--candidates", "150",
                 "--curve-points", "0", "--fixed", str(out), "--exclude", "wrist_3_joint", "--position-only"]) == 0
    capsys.readouterr()
    more = (tmp_path / "more.csv").read_text().splitlines()
    assert more[1:11] == lines[1:] and all(float(r.split(",")[5]) == 0.0 for r in more[11:])
    for bad, words in ((args, "already exists"),
                       (args[:-1] + ["--model", "dh54", "--force"], "serial robots have the error models"),
                       (args[:-1] + ["--max-condition", "5", "--force"], "only for the IWR"),
                       (args[:-1] + ["--exclude", "q1=0", "--force"], "not a moving joint"),
                       (args[:-1] + ["--tip", "nope", "--force"], "nope"),
                       (["plan", "--poses", "10", "--out", str(tmp_path / "x.csv"), "--tip", "tool0"], "--tip"),
                       (["plan", "--poses", "10", "--out", str(tmp_path / "x.csv"), "--model", "offsets"], "offsets")):
        assert main(bad) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("iwr-calib: error:") and words in err[0], err


def test_plan_report_of_an_iwr_plan(tmp_path):
    from iwr_calib.model.robot import load_robot
    from iwr_calib.plan.campaign import plan_poses
    from iwr_calib.present.plan_report import write_plan_report

    res = plan_poses(load_robot("iwr"), 10, candidates=200, heldout=30, seed=0, curve_points=2, n_random=3)
    path = write_plan_report(res, tmp_path / "r.html")
    page = path.read_text()
    _self_contained(page)
    assert page.count('src="data:image/png;base64,') == 1 and "IWR hybrid robot" in page
    import html

    from iwr_calib.present.plan_view import plan_scene

    scene = html.unescape(re.search(r'<iframe[^>]*srcdoc="([^"]*)"', page).group(1))
    want = plan_scene(res, seed=0)
    ref = want.static_html()                     # the same scene (meshcat's object uuids differ)
    assert abs(len(scene) - len(ref)) < 1e-3 * len(ref) and "planned: 10 tool poses to measure" in scene
    assert "iwr-calib: 10 planned vs 10 random poses" in scene
    paths = want.object_paths()
    assert any(p.startswith("/meshcat/robot/") and "/visuals/" in p for p in paths)
    assert sum(p.startswith("/meshcat/planned/") and p.endswith("/point") for p in paths) == 10
    n_rows = len(re.findall(r"<td class=\"l\">planned</td>", page))
    assert n_rows == 10
    with pytest.raises(Exception, match="exists"):
        write_plan_report(res, path)


def test_serial_plan_scene_draws_the_chain(ur10):
    from iwr_calib.present.plan_view import plan_scene
    from iwr_calib.present.serial_view import skeleton_points

    res = plan_serial_poses(ur10, 6, candidates=100, heldout=20, seed=0, curve_points=0, n_random=2)
    pts, tips = skeleton_points(ur10, ur10.perturbed_model(ur10.zero()), res.q[:1], np.eye(4))
    assert np.allclose(pts[0, 0], 0) and np.allclose(tips[0], res.tip_poses()[0], atol=1e-12)
    paths = plan_scene(res, seed=0).object_paths()
    assert sum(p.startswith("/meshcat/robot/planned_1/link") for p in paths) == ur10.n_joints + 1
    assert sum(p.startswith("/meshcat/planned/") and p.endswith("/point") for p in paths) == 6
    assert sum(p.startswith("/meshcat/random/") and p.endswith("/point") for p in paths) == 6
