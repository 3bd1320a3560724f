"""Measurement planning, what only serial robots do (issues 13, 17): joint ranges and continuous joints,
the offsets model, the skeleton in the scene, simulated calibrations on the plan.

What every family shares (reproducible plans, kept poses and --exclude, targets, the command's
files and report) is tested over both families in ``tests/test_plan.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from iwr_calib.calibrate.objectives import LASER_TRACKER
from iwr_calib.cli.app import main
from iwr_calib.errors import UserError
from iwr_calib.family.registry import resolve
from iwr_calib.measure.observation import add_noise
from iwr_calib.plan.campaign import plan_poses
from iwr_calib.plan.region import parse_region
from iwr_calib.serial.calibration import calibrate_serial
from iwr_calib.serial.planning import serial_ranges
from iwr_calib.serial.simulate import DEFAULT_TRACKER_BASE, random_errors

SERIAL = resolve("ur10")


@pytest.fixture(scope="module")
def ur10():
    return SERIAL.load_robot("ur10")


def _achieved(rob, pb, idx, rng, position_only: bool) -> float:
    """Held-out RMS position error (m) after calibrating a random true robot (0.5 mm / 1 mrad per
    parameter, tracker 2 m away) measured with laser-tracker noise at candidates ``idx``."""
    truth = rob.perturbed_model(random_errors(rob, rng, 0.5e-3, 1e-3), DEFAULT_TRACKER_BASE)
    q = pb.candidates.readings[idx]
    meas = add_noise(rob.tool_poses(q, model=truth), LASER_TRACKER, rng)
    kw = {"p_meas": meas[:, :3, 3]} if position_only else {"T_meas": meas}
    cal = calibrate_serial(rob, q, reject_outliers=False, **kw)
    assert len(cal.identified) == len(pb.idx)          # the plan's identifiable set is the calibration's
    p_true = rob.tool_poses(pb.heldout.readings, model=truth)[:, :3, 3]
    p_cal = rob.tool_poses(pb.heldout.readings, model=cal.model)[:, :3, 3]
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
            res = plan_poses(SERIAL, ur10, n, candidates=600, heldout=100, seed=seed, curve_points=0, n_random=10,
                             position_only=pos)
            pb = res.problem
            assert pb.per_pose == (3 if pos else 6) and len(pb.idx) == (25 if pos else 30)
            pr.append(res.predicted_rms_m / res.random_median_m)
            rng = np.random.default_rng(100 + seed)
            a = _achieved(ur10, pb, res.chosen, rng, pos)
            plan_err.append(a)
            achieved.append(a)
            predicted.append(res.predicted_rms_m)
            for _ in range(3):
                idx = rng.choice(pb.candidates.n, n, replace=False)
                a = _achieved(ur10, pb, idx, rng, pos)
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


def test_serial_plan_within_joint_ranges_and_the_offsets_model(ur10):
    res = plan_poses(SERIAL, ur10, 12, candidates=300, heldout=50, seed=7, curve_points=0, n_random=4)
    q = res.readings()
    lo, hi = ur10.limits()
    assert q.shape == (12, 6) and np.all((q >= lo) & (q <= hi))
    # the URDF's +/-2 pi revolute limits are sampled in [-pi, pi]
    assert serial_ranges(ur10)["shoulder_pan_joint"] == (-np.pi, np.pi) and np.ptp(q[:, 0]) > 2.0
    assert np.allclose(res.configurations.tool, ur10.tool_poses(q), atol=0)
    d = res.to_dict()
    assert d["joints"] == ur10.joint_names and d["joint_kinds"] == ur10.kinds and d["tip"] == "tool0"
    assert d["joint_ranges"]["shoulder_pan_joint"] == [-np.pi, np.pi] and d["target_kinds"] == ["frame"]
    assert d["noise"] == {"position_m": LASER_TRACKER.position, "rotation_rad": LASER_TRACKER.rotation}
    # kept poses, a region, the offsets model
    region = parse_region("shoulder_pan_joint=0.3,elbow_joint=-1:1,wrist_3_joint", SERIAL.plan_region(ur10))
    assert region == {"shoulder_pan_joint": (0.3, 0.3), "elbow_joint": (-1.0, 1.0), "wrist_3_joint": (0.0, 0.0)}
    more = plan_poses(SERIAL, ur10, 10, candidates=300, heldout=50, seed=2, fixed=res.configurations, region=region,
                      curve_points=0, n_random=4, model="offsets")
    r = more.readings()
    assert more.n_fixed == 12 and np.array_equal(r[:12], q) and len(r) == 22
    assert np.all(r[12:, 0] == 0.3) and np.all(np.abs(r[12:, 2]) <= 1) and np.all(r[12:, 5] == 0)
    assert all(p.kind == "offset" or p.element in ("base", "tool") for p in more.problem.parameters)
    assert len(more.problem.idx) == 16 and more.to_dict()["model"] == "offsets"
    with pytest.raises(UserError, match="elbow_joint"):
        parse_region("elbow_joint=4", SERIAL.plan_region(ur10))
    with pytest.raises(UserError, match="not a moving joint"):
        parse_region("q1=0", SERIAL.plan_region(ur10))


def test_continuous_joints_are_planned_in_one_turn():
    kinova = SERIAL.load_robot("kinova")
    assert "continuous" in kinova.kinds
    res = plan_poses(SERIAL, kinova, 10, candidates=200, heldout=30, seed=0, curve_points=0, n_random=3)
    q = res.readings()
    cont = np.array([k == "continuous" for k in kinova.kinds])
    assert np.all(np.abs(q[:, cont]) <= np.pi) and np.ptp(q[:, cont]) > 3.0
    lo, hi = kinova.limits()
    assert np.all((q >= lo) & (q <= hi)) and res.predicted_rms_m < res.random_median_m


def test_serial_plan_scene_draws_the_chain(ur10):
    from iwr_calib.present.plan_view import plan_scene
    from iwr_calib.serial.view import skeleton_points

    res = plan_poses(SERIAL, ur10, 6, candidates=100, heldout=20, seed=0, curve_points=0, n_random=2)
    pts, tips = skeleton_points(ur10, ur10.perturbed_model(ur10.zero()), res.readings()[:1], np.eye(4))
    assert np.allclose(pts[0, 0], 0) and np.allclose(tips[0], res.configurations.tool[0], atol=1e-12)
    scene = plan_scene(res, seed=0)
    paths = scene.object_paths()
    assert sum(p.startswith("/meshcat/robot/planned_1/link") for p in paths) == ur10.n_joints + 1
    assert sum(p.startswith("/meshcat/planned/") and p.endswith("/point") for p in paths) == 6
    assert sum(p.startswith("/meshcat/random/") and p.endswith("/point") for p in paths) == 6
    assert "robot ur10 at planned pose 1 (skeleton" in scene.static_html()


def test_skeleton_points_are_the_joint_origins_of_plain_pinocchio(ur10):
    """The drawn skeleton (the robot's own frame kinematics) against Pinocchio's joint placements
    ``oMi`` computed here, at a perturbed model and random readings, under a base placement."""
    import pinocchio as pin

    from iwr_calib.serial.simulate import random_errors
    from iwr_calib.serial.view import skeleton_points

    rng = np.random.default_rng(4)
    model = ur10.perturbed_model(random_errors(ur10, rng, 1e-3, 2e-3), DEFAULT_TRACKER_BASE)
    lo, hi = ur10.limits()
    q = rng.uniform(np.maximum(lo, -3.0), np.minimum(hi, 3.0), size=(5, ur10.n_joints))
    root = np.asarray(DEFAULT_TRACKER_BASE, dtype=float)
    pts, tips = skeleton_points(ur10, model, q, root)
    data = model.createData()
    for i, qc in enumerate(ur10.configuration(q)):
        pin.forwardKinematics(model, data, qc)
        want = [root[:3, 3]] + [data.oMi[j].translation for j in ur10.joint_ids]
        tip = pin.updateFramePlacement(model, data, ur10.tool_id).homogeneous
        np.testing.assert_allclose(pts[i, :-1], np.array(want), rtol=0, atol=1e-14)
        np.testing.assert_allclose(tips[i], tip, rtol=0, atol=1e-14)
        np.testing.assert_allclose(pts[i, -1], tip[:3, 3], rtol=0, atol=1e-14)


def test_plan_command_refuses_the_iwr_options_for_a_serial_robot(tmp_path, capsys):
    args = ["plan", "--robot", "ur5", "--poses", "10", "--out", str(tmp_path / "plan.csv"), "--candidates", "200"]
    for bad, words in ((["--model", "dh54"], "serial robots have the error models"),
                       (["--max-condition", "5"], "only for the IWR"),
                       (["--noise", "3e-6,3e-6,1e-5"], "no leg readings"),
                       (["--exclude", "q1=0"], "not a moving joint"),
                       (["--tip", "nope"], "nope")):
        assert main(args + bad) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("iwr-calib: error:") and words in err[0], err
    assert not (tmp_path / "plan.csv").exists()


def test_show_draws_the_skeleton_at_the_readings(ur10, tmp_path):
    """``show`` for a serial robot: the skeleton of the nominal robot at the given readings (one sphere
    per root and moving joint, the tip's triad) and the tip pose the robot's kinematics give."""
    from iwr_calib.serial.show import show_serial_readings

    q = np.array([0.2, -0.9, 1.1, -0.3, 0.5, 0.1])
    shown = show_serial_readings(ur10, ",".join(map(repr, q.tolist())), tmp_path / "s.html")
    np.testing.assert_allclose(shown.T_W_tip, ur10.tool_poses(q[None])[0], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(shown.readings, q)
    home = show_serial_readings(ur10, None, tmp_path / "h.html")
    lo, hi = ur10.model.lowerPositionLimit[ur10.idx_q], ur10.model.upperPositionLimit[ur10.idx_q]
    np.testing.assert_array_equal(home.readings, np.clip(np.zeros(6), lo, hi))
    assert shown.lines()[-1] == f"wrote {tmp_path / 's.html'}"
