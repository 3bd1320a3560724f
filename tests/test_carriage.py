"""The IWR's own compensation (:mod:`iwr_calib.iwr.compensation`, :mod:`iwr_calib.iwr.carriage`): the carriage.

What is checked, and against what (what every family shares is in ``test_compensate.py``):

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
* the command line: the carriage given or held (``--keep``), the nominal robot, the IWR's own
  one-line errors (a position alone, part of the carriage); the target hook (a frame target's
  desired pose becomes the tool's).
"""

from __future__ import annotations

import csv
import types

import numpy as np
import pytest

from compensation_cases import iwr_sim, read_csv, run
from iwr_calib.iwr.carriage import CARRIAGE, MIN_ELEVATION, Criterion, joint_bounds, leg_bounds
from iwr_calib.iwr.compensation import compensate, declared_targets
from iwr_calib.measure import simulate as S
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations


@pytest.fixture(scope="module")
def sim():
    return iwr_sim()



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
def write_iwr_poses(path, T, q=None, extra=None, columns=("x", "y", "z", "qx", "qy", "qz", "qw")):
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


@pytest.fixture(scope="module")
def cal_file(sim, tmp_path_factory):
    from iwr_calib.calibrate.calfile import save_calibration

    path = tmp_path_factory.mktemp("comp") / "cal.json"
    save_calibration(sim.cal, path)
    return path


@pytest.mark.parametrize("given", [False, True])
def test_cli_carriage_given_or_chosen_round_trip(sim, cal_file, tmp_path, capsys, given):
    T = sim.T[:6]
    names = [f"p{i}" for i in range(len(T))]
    poses = write_iwr_poses(tmp_path / "poses.csv", T, sim.ex.validation.q[:6] if given else None, names)
    cmds, pred = tmp_path / "commands.csv", tmp_path / "pred.csv"
    rc, out, err = run(capsys, "compensate", poses, "--calibration", cal_file, "--out", cmds)
    assert rc == 0, err
    assert ("(carriage as given; readings SI: m, rad)" if given else "carriage q1,q2,q3,q4 chosen") in out
    rows = read_csv(cmds)
    assert list(rows[0])[:10] == ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]
    assert [r["name"] for r in rows] == names and [r["poses_row"] for r in rows] == ["1", "2", "3", "4", "5", "6"]
    if given:
        assert [[float(r[c]) for c in CARRIAGE] for r in rows] == sim.ex.validation.q[:6].tolist()
    rc, _, err = run(capsys, "predict", cmds, "--calibration", cal_file, "--out", pred)
    assert rc == 0, err
    back = read_csv(pred)
    p = np.array([[float(r[c]) for c in ("x", "y", "z")] for r in back])
    quat = np.array([[float(r[c]) for c in ("qx", "qy", "qz", "qw")] for r in back])
    assert np.abs(p - T[:, :3, 3]).max() < 1e-9
    assert se3.rotation_error(se3.quat_to_matrix(quat), T[:, :3, :3]).max() < 1e-9


def test_cli_keep_holds_the_named_joints(sim, cal_file, tmp_path, capsys):
    T, q = sim.T[:3], sim.ex.validation.q[:3]
    poses = write_iwr_poses(tmp_path / "poses.csv", T, q)
    cmds = tmp_path / "commands.csv"
    rc, out, err = run(capsys, "compensate", poses, "--calibration", cal_file, "--out", cmds, "--keep", "q1,q3")
    assert rc == 0, err
    assert "carriage q2,q4 chosen" in out
    rows = read_csv(cmds)
    assert [float(r["q1"]) for r in rows] == q[:, 0].tolist() and [float(r["q3"]) for r in rows] == q[:, 2].tolist()
    assert np.all(np.abs(np.array([[float(r[c]) for c in ("q2", "q4")] for r in rows]) - q[:, [1, 3]]) > 1e-6)


def test_cli_without_calibration_uses_the_nominal_robot(tmp_path, capsys):
    robot = load_robot("iwr")
    cfg = sample_configurations(robot.geometry, robot.ranges, 3, 5)
    poses = write_iwr_poses(tmp_path / "poses.csv", cfg.T_M_T, cfg.q)
    cmds = tmp_path / "commands.csv"
    rc, _, err = run(capsys, "compensate", poses, "--out", cmds)
    assert rc == 0, err
    legs = np.array([[float(r[f"l{i}"]) for i in range(1, 7)] for r in read_csv(cmds)])
    np.testing.assert_allclose(legs, cfg.legs, atol=1e-12, rtol=0)


@pytest.mark.parametrize("case, message", [
    ("position_only", "orientation columns qx,qy,qz,qw are missing; a desired position alone does not fix the tool's"),
    ("partial_q", "carriage columns q3,q4 are missing; give all of q1..q4, or name the ones to hold with --keep"),
    ("bad_keep", "--keep: 'q5' is not a list of carriage joints"),
    ("keep_missing", "column q2 is missing (--keep q1,q2 holds it at the file's values)"),
])
def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, case, message):
    p = tmp_path / "poses.csv"
    keep = []
    if case == "position_only":
        p.write_text("x,y,z\n0,0,-0.3\n")
    elif case == "partial_q":
        p.write_text("x,y,z,qx,qy,qz,qw,q1,q2\n0,0,-0.3,0,0,0,1,0,0\n")
    else:
        p.write_text("x,y,z,qx,qy,qz,qw,q1\n0,0,-0.3,0,0,0,1,0\n")
        keep = ["--keep", "q5" if case == "bad_keep" else "q1,q2"]
    rc, _, err = run(capsys, "compensate", p, "--out", tmp_path / "c.csv", *keep)
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "c.csv").exists()


def test_declared_targets_of_a_geometry():
    robot = load_robot("iwr")
    assert declared_targets(robot.geometry) == ()
    P = se3.exp6(np.array([0.03, -0.02, 0.05, 0.1, 0.2, -0.3]))
    g = robot.geometry.copy(targets=np.stack([np.eye(4), P]), target_kinds=("point", "frame"),
                            target_names=("target1", "target3"))
    t = declared_targets(g)
    assert [(x.name, x.index, x.kind, x.slot) for x in t] == [("target1", 1, "point", 0), ("target3", 3, "frame", 1)]


def test_target_poses_become_tool_poses(sim, tmp_path):
    """A frame target k: its desired pose X gives the tool pose T_M_T = X @ inv(placement) (the targets API
    hook): the commands for target 3's poses are those for the tool poses, and ``predict``'s target columns
    (``fam.predict``) give X back; a point target or an undeclared one is refused."""
    from iwr_calib.deploy.poses import read_desired_poses, tool_pose_of_target
    from iwr_calib.errors import InputError
    from iwr_calib.iwr.family import FAMILY

    P = se3.exp6(np.array([0.03, -0.02, 0.05, 0.1, 0.2, -0.3]))
    T = sim.T[:3]
    np.testing.assert_allclose(tool_pose_of_target(T @ P, P), T, atol=1e-14)
    g = sim.cal.geometry.copy(targets=np.stack([np.eye(4), P]), target_kinds=("point", "frame"),
                              target_names=("target1", "target3"))
    cal = types.SimpleNamespace(geometry=g)
    spec = FAMILY.desired_pose_columns(sim.robot, cal)
    path = write_iwr_poses(tmp_path / "t.csv", T @ P, columns=("x3", "y3", "z3", "qx3", "qy3", "qz3", "qw3"))
    poses = read_desired_poses(path, spec)
    assert (poses.frame, poses.slot, poses.label) == (3, 1, "target 3")
    np.testing.assert_allclose(poses.T, T @ P, atol=1e-12)
    got = FAMILY.solve_commands(sim.robot, cal, poses)
    tool = FAMILY.solve_commands(sim.robot, cal, read_desired_poses(write_iwr_poses(tmp_path / "tool.csv", T), spec))
    assert got.reachable.all() and tool.reachable.all()
    np.testing.assert_allclose(got.readings, tool.readings, atol=1e-9, rtol=0)
    X = FAMILY.predict(sim.robot, cal, got.readings).targets[:, 1]
    assert np.abs(X[:, :3, 3] - (T @ P)[:, :3, 3]).max() < 1e-9
    with pytest.raises(InputError, match="declares no target 3"):
        read_desired_poses(path, FAMILY.desired_pose_columns(sim.robot, None))
    point = write_iwr_poses(tmp_path / "p.csv", T, columns=("x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1"))
    with pytest.raises(InputError, match="target 1 \\(target1\\) is a point"):
        read_desired_poses(point, spec)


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
