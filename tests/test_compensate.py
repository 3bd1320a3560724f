"""Compensation (``iwr-calib compensate``, :mod:`iwr_calib.deploy.compensate`).

What is checked, and against what:

* commands of the calibrated model, sent to the TRUE robot (forward kinematics of the true
  geometry, an independent Newton solve), reach the desired poses to the calibration's held-out
  accuracy, carriage given, chosen and partly kept; nominal commands miss by about the "before"
  error of the nominal model; every command is inside its range;
* the chosen carriage is no worse, by its own stated criterion, than the carriage the simulation
  used nor than random feasible carriages; the criterion's condition number against
  ``np.linalg.cond`` of a finite-difference Jacobian;
* nominal commands for nominal-robot poses give back the readings that produced them;
* random reachable poses of a perturbed robot are all compensated with a chosen carriage (legs
  against the closed-form leg equations, forward kinematics from home to 1e-9 m); the mirror
  assembly, the cause of the refused rows before the elevation hinge, against closed forms;
* the report summary: its predicted error of nominal commands against the true robot's;
* the command line: round trip through ``predict`` to 1e-9 m / 1e-9 rad, exit 3 with the other
  rows written for unreachable rows, exit 2 with one line for bad input; the target hook.
"""

from __future__ import annotations

import csv
import types

import numpy as np
import pytest

from iwr_calib.calibrate import identify as I
from iwr_calib.calibrate.calfile import save_calibration
from iwr_calib.calibrate.registration import register_base
from iwr_calib.calibrate.validate import pose_errors
from iwr_calib.cli.app import main
from iwr_calib.deploy.carriage import CARRIAGE, MIN_ELEVATION, Criterion, joint_bounds, leg_bounds
from iwr_calib.deploy.compensate import compensate
from iwr_calib.deploy.poses import declared_targets, read_poses, tool_pose_of_target
from iwr_calib.iwr import simulation as S
from iwr_calib.measure.dataset import LASER_TRACKER
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import WorkspaceLimits, sample_configurations

LIMITS = WorkspaceLimits(xy=0.04, z=(0.01, 0.30), rotation=0.15)


@pytest.fixture(scope="module")
def sim():
    robot = load_robot("iwr")
    # the identification poses cover the strokes (legs up to their far end), as the commands will
    ex = S.simulate(robot, model="full", errors="random", n_identification=50, n_validation=12,
                    noise=LASER_TRACKER, seed=3, limits=LIMITS)
    cal = I.calibrate(robot, ex.identification, model="full")
    # held-out accuracy of the calibration: 300 more random configurations of the true robot
    cfg = sample_configurations(ex.true_geometry, robot.ranges, 300, 99, limits=LIMITS)
    fk = K.tool_poses(cal.geometry, cfg.q, cfg.legs, cfg.T_M_T)
    e_pos = np.linalg.norm(fk.T_M_T[:, :3, 3] - cfg.T_M_T[:, :3, 3], axis=1)
    e_rot = se3.rotation_error(fk.T_M_T[:, :3, :3], cfg.T_M_T[:, :3, :3])
    before = pose_errors(robot.geometry, ex.validation, ex.validation_truth)
    return types.SimpleNamespace(robot=robot, ex=ex, cal=cal, T=ex.validation_truth,
                                 held_out_pos=float(e_pos.max()), held_out_rot=float(e_rot.max()),
                                 held_out_pos_rms=float(np.sqrt(np.mean(e_pos ** 2))),
                                 held_out_rot_rms=float(np.sqrt(np.mean(e_rot ** 2))),
                                 before_pos=float(np.sqrt(np.mean(before["position"] ** 2))))


def reached(sim, cmd):
    """Poses the TRUE robot reaches with the commands (its own forward kinematics)."""
    fk = K.tool_poses(sim.ex.true_geometry, cmd.q, cmd.legs, sim.T)
    dp = np.linalg.norm(fk.T_M_T[:, :3, 3] - sim.T[:, :3, 3], axis=1)
    return dp, se3.rotation_error(fk.T_M_T[:, :3, :3], sim.T[:, :3, :3])


def within_ranges(robot, cmd) -> bool:
    qlo, qhi = joint_bounds(robot.ranges)
    llo, lhi = leg_bounds(robot.ranges)
    return bool(np.all((cmd.q >= qlo) & (cmd.q <= qhi)) and np.all((cmd.legs >= llo) & (cmd.legs <= lhi)))


@pytest.mark.parametrize("mode", ["given", "chosen", "keep"])
def test_calibrated_commands_put_the_true_robot_on_the_desired_poses(sim, mode):
    q = {"given": sim.ex.validation.q, "chosen": None, "keep": sim.ex.validation.q}[mode]
    free = np.array([False, True, False, True]) if mode == "keep" else None
    cal_cmd = compensate(sim.cal.geometry, sim.robot.ranges, sim.T, q, free=free)
    nom_cmd = compensate(sim.robot.geometry, sim.robot.ranges, sim.T, q, free=free)
    assert cal_cmd.reachable.all() and nom_cmd.reachable.all()
    assert within_ranges(sim.robot, cal_cmd) and within_ranges(sim.robot, nom_cmd)
    dp, dr = reached(sim, cal_cmd)
    print(mode, "reached: pos rms %.3g max %.3g rot rms %.3g max %.3g; held out: pos rms %.3g max %.3g rot rms %.3g "
          "max %.3g" % (np.sqrt(np.mean(dp**2)), dp.max(), np.sqrt(np.mean(dr**2)), dr.max(), sim.held_out_pos_rms,
                        sim.held_out_pos, sim.held_out_rot_rms, sim.held_out_rot))
    assert sim.held_out_pos < 2e-5                       # the calibration itself is good
    assert np.sqrt(np.mean(dp ** 2)) <= 2 * sim.held_out_pos_rms and dp.max() <= 1.5 * sim.held_out_pos
    assert np.sqrt(np.mean(dr ** 2)) <= 2 * sim.held_out_rot_rms and dr.max() <= 1.5 * sim.held_out_rot
    dp_nom, _ = reached(sim, nom_cmd)
    rms_nom = np.sqrt(np.mean(dp_nom ** 2))
    assert 0.5 * sim.before_pos < rms_nom < 2.0 * sim.before_pos      # about the "before" error (mm)
    if mode == "keep":
        np.testing.assert_array_equal(cal_cmd.q[:, [0, 2]], sim.ex.validation.q[:, [0, 2]])
        assert np.all(np.abs(cal_cmd.q[:, [1, 3]] - sim.ex.validation.q[:, [1, 3]]) > 1e-6)
    if mode == "given":
        np.testing.assert_array_equal(cal_cmd.q, sim.ex.validation.q)


def test_chosen_carriage_is_best_by_its_own_criterion(sim):
    """The optimiser beats the simulation's carriage and 200 random carriages whose legs fit."""
    geom, ranges = sim.cal.geometry, sim.robot.ranges
    crit = Criterion(geom, ranges)
    cmd = compensate(geom, ranges, sim.T)
    qlo, qhi = joint_bounds(ranges)
    llo, lhi = leg_bounds(ranges)
    rng = np.random.default_rng(0)
    mid_dev = []
    for i, T in enumerate(sim.T):
        best = crit.cost(cmd.q[i][None], T[None])[0]
        assert best <= crit.cost(sim.ex.validation.q[i][None], T[None])[0] + 1e-9
        cand = rng.uniform(qlo, qhi, (200, 4))
        legs = K.leg_lengths(geom, cand, np.broadcast_to(T, (200, 4, 4)))
        fits = np.all((legs >= llo) & (legs <= lhi), axis=1)
        if fits.any():
            assert best <= crit.cost(cand[fits], T[None]).min() + 1e-9
        mid_dev.append(np.abs(cmd.legs[i] - (llo + lhi) / 2).max())
    # legs near mid-stroke: within a third of the half stroke (random data use the whole stroke)
    assert max(mid_dev) < (lhi[0] - llo[0]) / 6
    assert np.abs(sim.ex.validation.legs - (llo + lhi) / 2).max() > (lhi[0] - llo[0]) / 4


def test_condition_number_matches_a_finite_difference_jacobian(sim):
    geom = sim.robot.geometry
    crit = Criterion(geom, sim.robot.ranges)
    X = geom.home @ se3.exp6(np.array([0.01, -0.02, 0.12, 0.05, -0.08, 0.1]))
    h = 1e-6
    J = np.empty((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        lp = np.linalg.norm(se3.transform_points(X @ se3.exp6(e), geom.B) - geom.A, axis=1)
        lm = np.linalg.norm(se3.transform_points(X @ se3.exp6(-e), geom.B) - geom.A, axis=1)
        J[:, k] = (lp - lm) / (2 * h)
    J[:, 3:] /= np.mean(np.linalg.norm(geom.B, axis=1))
    kappa = crit.condition(K.platform_jacobian(geom, X[None]))[0]
    assert kappa == pytest.approx(np.linalg.cond(J), rel=1e-6)


def test_nominal_commands_give_back_the_readings_of_nominal_poses():
    robot = load_robot("iwr")
    cfg = sample_configurations(robot.geometry, robot.ranges, 30, 4)
    cmd = compensate(robot.geometry, robot.ranges, cfg.T_M_T, cfg.q)
    assert cmd.reachable.all()
    np.testing.assert_allclose(cmd.legs, cfg.legs, atol=1e-12, rtol=0)
    assert np.nanmax(cmd.position_check) < 1e-9


def test_out_of_range_rows_are_reported_not_clipped():
    robot = load_robot("iwr")
    cfg = sample_configurations(robot.geometry, robot.ranges, 3, 5)
    q = cfg.q.copy()
    q[1, 0] = 0.9                                   # q1 outside [0, 0.8] m
    T = cfg.T_M_T.copy()
    T[2, 2, 3] += 1.0                               # 1 m above: legs far beyond the stroke
    cmd = compensate(robot.geometry, robot.ranges, T, q)
    assert cmd.reachable.tolist() == [True, False, False]
    assert "q1 = 0.9 m, outside the joint range" in cmd.reasons[1]
    assert "outside the stroke" in cmd.reasons[2]
    assert cmd.q[1, 0] == 0.9                       # not clipped
    chosen = compensate(robot.geometry, robot.ranges, T)
    assert chosen.reachable.tolist() == [True, True, False]
    assert chosen.reasons[0] is None and chosen.reasons[2]   # no carriage gets there


# ----------------------------------------------------------------------------- files and CLI
def write_poses(path, T, q=None, extra=None, columns=("x", "y", "z", "qx", "qy", "qz", "qw")):
    quat = se3.matrix_to_quat(T[:, :3, :3])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        head = list(columns) + (list(CARRIAGE) if q is not None else []) + (["name"] if extra is not None else [])
        w.writerow(head)
        for i in range(len(T)):
            row = [repr(float(v)) for v in np.concatenate([T[i, :3, 3], quat[i]])]
            row += [repr(float(v)) for v in q[i]] if q is not None else []
            row += [extra[i]] if extra is not None else []
            w.writerow(row)
    return path


def read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def run(capsys, *argv):
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def cal_file(sim, tmp_path_factory):
    path = tmp_path_factory.mktemp("comp") / "cal.json"
    save_calibration(sim.cal, path)
    return path


@pytest.mark.parametrize("given", [False, True])
def test_cli_round_trip_through_predict(sim, cal_file, tmp_path, capsys, given):
    T = sim.T[:6]
    names = [f"p{i}" for i in range(len(T))]
    poses = write_poses(tmp_path / "poses.csv", T, sim.ex.validation.q[:6] if given else None, names)
    cmds, pred = tmp_path / "commands.csv", tmp_path / "pred.csv"
    rc, out, err = run(capsys, "compensate", poses, "--calibration", cal_file, "--out", cmds)
    assert rc == 0, err
    assert ("carriage as given" if given else "carriage q1,q2,q3,q4 chosen") in out
    rows = read_csv(cmds)
    assert list(rows[0])[:10] == ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]
    assert [r["name"] for r in rows] == names and [r["poses_row"] for r in rows] == ["1", "2", "3", "4", "5", "6"]
    rc, _, err = run(capsys, "predict", cmds, "--calibration", cal_file, "--out", pred)
    assert rc == 0, err
    back = read_csv(pred)
    p = np.array([[float(r[c]) for c in ("x", "y", "z")] for r in back])
    quat = np.array([[float(r[c]) for c in ("qx", "qy", "qz", "qw")] for r in back])
    assert np.abs(p - T[:, :3, 3]).max() < 1e-9
    assert se3.rotation_error(se3.quat_to_matrix(quat), T[:, :3, :3]).max() < 1e-9


def test_cli_unreachable_row_exit_3_others_written(sim, cal_file, tmp_path, capsys):
    T = sim.T[:4].copy()
    T[2, 2, 3] += 1.0
    poses = write_poses(tmp_path / "poses.csv", T)
    cmds = tmp_path / "commands.csv"
    rc, out, err = run(capsys, "compensate", poses, "--calibration", cal_file, "--out", cmds)
    assert rc == 3
    assert "row 3: cannot be reached" in err and "row 1" not in err
    assert "compensated 3 of 4" in out
    assert [r["poses_row"] for r in read_csv(cmds)] == ["1", "2", "4"]


def test_cli_keep_holds_the_named_joints(sim, cal_file, tmp_path, capsys):
    T, q = sim.T[:3], sim.ex.validation.q[:3]
    poses = write_poses(tmp_path / "poses.csv", T, q)
    cmds = tmp_path / "commands.csv"
    rc, out, err = run(capsys, "compensate", poses, "--calibration", cal_file, "--out", cmds, "--keep", "q1,q3")
    assert rc == 0, err and "carriage q2,q4 chosen" in out
    rows = read_csv(cmds)
    assert [float(r["q1"]) for r in rows] == q[:, 0].tolist() and [float(r["q3"]) for r in rows] == q[:, 2].tolist()


def test_cli_without_calibration_uses_the_nominal_robot(tmp_path, capsys):
    robot = load_robot("iwr")
    cfg = sample_configurations(robot.geometry, robot.ranges, 3, 5)
    poses = write_poses(tmp_path / "poses.csv", cfg.T_M_T, cfg.q)
    cmds = tmp_path / "commands.csv"
    rc, _, err = run(capsys, "compensate", poses, "--out", cmds)
    assert rc == 0, err
    legs = np.array([[float(r[f"l{i}"]) for i in range(1, 7)] for r in read_csv(cmds)])
    np.testing.assert_allclose(legs, cfg.legs, atol=1e-12, rtol=0)


@pytest.mark.parametrize("case, message", [
    ("position_only", "orientation columns qx,qy,qz,qw are missing"),
    ("partial_q", "carriage columns q3,q4 are missing"),
    ("bad_keep", "--keep: 'q5' is not a list of carriage joints"),
    ("keep_missing", "column q2 is missing"),
    ("bad_cell", "row 2, column y: 'abc' is not a number"),
])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, case, message):
    p = tmp_path / "poses.csv"
    keep = []
    if case == "position_only":
        p.write_text("x,y,z\n0,0,-0.3\n")
    elif case == "partial_q":
        p.write_text("x,y,z,qx,qy,qz,qw,q1,q2\n0,0,-0.3,0,0,0,1,0,0\n")
    elif case in ("bad_keep", "keep_missing"):
        p.write_text("x,y,z,qx,qy,qz,qw,q1\n0,0,-0.3,0,0,0,1,0\n")
        keep = ["--keep", "q5" if case == "bad_keep" else "q1,q2"]
    else:
        p.write_text("x,y,z,qx,qy,qz,qw\n0,0,-0.3,0,0,0,1\n0,abc,-0.3,0,0,0,1\n")
    rc, _, err = run(capsys, "compensate", p, "--out", tmp_path / "c.csv", *keep)
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "c.csv").exists()


def test_declared_targets_of_a_geometry():
    robot = load_robot("iwr")
    assert declared_targets(robot.geometry) == ()
    P = se3.exp6(np.array([0.03, -0.02, 0.05, 0.1, 0.2, -0.3]))
    g = robot.geometry.copy(targets=np.stack([np.eye(4), P]), target_kinds=("point", "frame"),
                            target_names=("target1", "target3"))
    t = declared_targets(g)
    assert [(x.name, x.index, x.kind) for x in t] == [("target1", 1, "point"), ("target3", 3, "frame")]
    np.testing.assert_array_equal(t[1].placement, P)


def test_target_poses_become_tool_poses(tmp_path):
    """A frame target k: T_M_T = X_target @ inv(placement) (the targets API hook)."""
    P = se3.exp6(np.array([0.03, -0.02, 0.05, 0.1, 0.2, -0.3]))
    T = se3.exp6(np.array([[0.1, 0.2, -0.3, 0.01, 0.02, 0.03], [0.0, 0.1, -0.4, -0.1, 0.0, 0.2]]))
    np.testing.assert_allclose(tool_pose_of_target(T @ P, P), T, atol=1e-14)
    target = types.SimpleNamespace(name="target2", index=2, kind="frame", placement=P)
    path = write_poses(tmp_path / "t.csv", T @ P, columns=("x2", "y2", "z2", "qx2", "qy2", "qz2", "qw2"))
    poses = read_poses(path, targets=(target,))
    assert poses.target == "target2"
    np.testing.assert_allclose(poses.T_M_T, T, atol=1e-12)
    from iwr_calib.errors import InputError

    with pytest.raises(InputError, match="declares no target 2"):
        read_poses(path)
    point = types.SimpleNamespace(name="target2", index=2, kind="point", placement=np.eye(4))
    with pytest.raises(InputError, match="is a point"):
        read_poses(path, targets=(point,))


def test_compensation_summary_for_the_report(sim):
    """Predicted error of nominal commands (calibrated model) against the TRUE robot's error."""
    import json

    from iwr_calib.deploy.compensation_report import compensation_summary

    data = sim.ex.validation
    table, fig = compensation_summary(sim.robot.geometry, sim.cal.geometry, data.q, data.T_M_T, legs=data.legs)
    json.dumps(table)
    assert table["n_poses"] == table["n_closed"] == data.n and table["nominal_registered"]
    assert len(fig.axes) == 2
    g0 = sim.robot.geometry.copy(base=register_base(sim.robot.geometry, data.q, data.legs, data.T_M_T[:, :3, 3]))
    legs_nom = K.leg_lengths(g0, data.q, data.T_M_T)
    true = K.tool_poses(sim.ex.true_geometry, data.q, legs_nom, data.T_M_T).T_M_T
    dp_true = np.linalg.norm(true[:, :3, 3] - data.T_M_T[:, :3, 3], axis=1)
    dp = np.array([p["position_error_m"] for p in table["per_pose"]])
    assert np.abs(dp - dp_true).max() < 3e-5                     # the calibrated model predicts it
    assert table["nominal_commands_pos_rms_m"] > 100 * sim.held_out_pos_rms
    corr = np.array([p["leg_correction_m"] for p in table["per_pose"]])
    np.testing.assert_allclose(corr, K.leg_lengths(sim.cal.geometry, data.q, data.T_M_T) - legs_nom, atol=1e-15)


def test_poses_in_mm_deg_read_as_si(tmp_path):
    T = se3.exp6(np.array([[0.1, 0.2, -0.3, 0.01, 0.02, 0.03]]))
    q = np.array([[0.1, -0.2, 0.5, 0.25]])
    si = read_poses(write_poses(tmp_path / "si.csv", T, q))
    Tmm = T.copy()
    Tmm[:, :3, 3] *= 1000
    mm = read_poses(write_poses(tmp_path / "mm.csv", Tmm, q * [1000, 1000, 180 / np.pi, 180 / np.pi]), units="mm-deg")
    np.testing.assert_allclose(mm.T_M_T, si.T_M_T, atol=1e-15)
    np.testing.assert_allclose(mm.q, si.q, atol=1e-15)
    np.testing.assert_allclose(si.T_M_T, T, atol=1e-15)


@pytest.mark.parametrize("seed", [5, 10])
def test_reachable_poses_are_all_compensated_with_a_chosen_carriage(seed):
    """Random reachable poses (in-range configurations of a perturbed robot, in the working
    assembly mode) are all compensated with a chosen carriage; only poses no carriage reaches
    (1 m above: legs beyond the stroke, or only in another assembly mode) are refused.  Regression: before the criterion's
    base-plane hinge the optimiser could put the platform at the mirror image of its pose in
    the plane of the universal joints (same legs), 0.6-0.8 m from where the robot goes (seed 5:
    the nominal robot's second pose; seed 10: 4 of these 40)."""
    robot = load_robot("iwr")
    if seed == 5:
        geom, n = robot.geometry, 3
    else:
        em = S.EM.make_error_model("full", robot.geometry, robot.config)
        geom, n = em.geometry(S.true_errors(em, "random", np.random.default_rng(seed))), 40
    cfg = sample_configurations(geom, robot.ranges, n, seed + 1 if seed == 10 else seed)
    # the generating readings are a witness: the forward kinematics from home gives the pose back
    fk = K.tool_poses(geom, cfg.q, cfg.legs)
    assert np.abs(fk.T_M_T - cfg.T_M_T).max() < 1e-9
    far = cfg.T_M_T[:2].copy()
    far[:, 2, 3] += 1.0
    T = np.concatenate([cfg.T_M_T, far])
    cmd = compensate(geom, robot.ranges, T)
    assert cmd.reachable.tolist() == [True] * n + [False, False], cmd.reasons
    assert all(cmd.reasons[n:])        # legs beyond the stroke, or (a tilted platform) another assembly
    ok = cmd.reachable
    got = types.SimpleNamespace(q=cmd.q[ok], legs=cmd.legs[ok])
    assert within_ranges(robot, got)
    # the leg equations |X B_i - A_i| = reading + offset, directly (X: platform in H) ...
    X = se3.inv(K.carriage_poses(geom, got.q)) @ cfg.T_M_T
    d = np.einsum("nij,kj->nki", X[:, :3, :3], geom.B) + X[:, None, :3, 3] - geom.A
    np.testing.assert_allclose(np.linalg.norm(d, axis=2), got.legs + geom.leg_offsets, atol=1e-12, rtol=0)
    # ... and the round trip: the forward kinematics from home (as `predict`) gives the poses back
    back = K.tool_poses(geom, got.q, got.legs).T_M_T
    assert np.linalg.norm(back[:, :3, 3] - cfg.T_M_T[:, :3, 3], axis=1).max() < 1e-9
    assert se3.rotation_error(back[:, :3, :3], cfg.T_M_T[:, :3, :3]).max() < 1e-9


def test_the_mirror_assembly_has_the_same_legs_and_is_penalised():
    """The cause of the regression above: the platform pose mirrored in the plane of the A_i
    (z = 0 in H, planar nominal A and B) has the same legs (closed form, numpy), conditioning and
    tilt angle, but the legs point below the plane: the elevation (the sine, z / length) is
    negative there, and only the elevation hinge sees it."""
    robot = load_robot("iwr")
    geom = robot.geometry
    crit = Criterion(geom, robot.ranges)
    X = geom.home @ se3.exp6(np.array([0.01, -0.02, 0.12, 0.05, -0.08, 0.1]))
    F = np.diag([1.0, 1.0, -1.0, 1.0])
    Xm = F @ X @ F                                   # a proper rotation: B_i (z = 0 in T) mirrored
    legs = [np.linalg.norm(se3.transform_points(Y, geom.B) - geom.A, axis=1) for Y in (X, Xm)]
    np.testing.assert_allclose(legs[0], legs[1], atol=1e-15)
    d = se3.transform_points(X, geom.B) - geom.A
    for Y, sign in ((X, 1), (Xm, -1)):
        e = crit.elevation(Y[None], K.platform_jacobian(geom, Y[None]))[0]
        np.testing.assert_allclose(e, sign * d[:, 2] / legs[0], atol=1e-12)
    assert np.all(d[:, 2] / legs[0] > MIN_ELEVATION)
    # the other terms of the criterion cannot tell them apart (same legs, kappa, tilt angle)
    q = np.array([[0.4, -0.1, 1.0, 0.3]])
    r, rm = (crit.residuals(q, K.carriage_poses(geom, q) @ Y)[0] for Y in (X, Xm))
    np.testing.assert_allclose(r[:7], rm[:7], atol=1e-9)
    assert np.linalg.norm(r[7:10]) == pytest.approx(np.linalg.norm(rm[7:10]), abs=1e-12)
    assert np.all(r[16:] == 0)
    np.testing.assert_allclose(rm[16:], crit.hinge_weight * (MIN_ELEVATION + d[:, 2] / legs[0]), rtol=1e-12)
