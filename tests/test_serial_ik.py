"""Serial robots' own compensation (:mod:`iwr_calib.serial.ik`, :mod:`iwr_calib.serial.compensation`), on the
UR5 and kinova of example-robot-data (what every family shares is in ``test_compensate.py``).

* joint commands from the calibrated model, sent to the TRUE model (Pinocchio forward
  kinematics of the simulated truth), reach the desired poses to the calibration's held-out
  accuracy (300 further random configurations); nominal commands miss by about the "before"
  error; all commands within the joint limits; the calibrated model's forward kinematics of
  the commands returns the desired poses to 1e-9 m / 1e-9 rad;
* started next to known readings, the solver gives those readings back (a 6-DoF arm has
  isolated solutions); position targets; an unreachable pose is reported, the others solved;
* continuous joints (kinova) and a target frame off the tip: plain Pinocchio forward kinematics
  of the commands (cos/sin configuration built here) gives the desired positions back;
* the command line (issue 20, item 4): a UR5 calibrated with the command line (0.5 mm / 1 mrad
  errors, 20 um noise): its commands, set on the TRUE model (plain Pinocchio forward
  kinematics), reach the desired poses to the held-out accuracy ``validate`` reports, nominal
  commands miss by about its "before" error, every command within the URDF's limits (read from
  the URDF here); positions of a target (target 1 at the tip; target 2 of a two-target
  calibration) round trip through ``predict``; the optional joint columns are starting readings
  (readings of a nominal pose come back); a pose beyond a joint limit is reported, not clipped;
  the serial robots' own one-line errors.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from compensation_cases import commands, plain_fk, read_csv, run, ur5_sim, write_poses
from iwr_calib.model import se3
from iwr_calib.serial.chain import SerialRobot, calibrate_serial, simulate_serial, validate_serial
from iwr_calib.serial.csvdata import write_serial_csv
from iwr_calib.serial.ik import joint_limits, serial_ik
from iwr_calib.serial.load import example_robot_urdf, load_serial

pytest.importorskip("example_robot_data")
TARGET = se3.exp6(np.array([0.05, 0.03, 0.04, 0.0, 0.0, 0.0]))   # a reflector off the flange axis


@pytest.fixture(scope="module")
def ur5():
    return SerialRobot.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def experiment(ur5):
    ex = simulate_serial(ur5, n_identification=60, n_validation=15, seed=1)
    cal = calibrate_serial(ur5, ex.q_id, ex.T_id)
    q = ur5.random_configurations(300, np.random.default_rng(7))
    T_true, T_cal = ur5.tool_poses(q, model=ex.model_true), ur5.tool_poses(q, model=cal.model)
    held = np.linalg.norm(T_cal[:, :3, 3] - T_true[:, :3, 3], axis=1)
    before = validate_serial(ur5, ex.q_va, ex.truth_va, calibration=cal)["before"]
    return ex, cal, held, before


def test_calibrated_joint_commands_reach_the_true_robots_poses(ur5, experiment):
    ex, cal, held, before = experiment
    desired = ex.truth_va
    cmd = serial_ik(ur5, cal.model, desired)
    assert cmd.converged.all()
    lo, hi = joint_limits(ur5, cal.model)
    assert np.all((cmd.q >= lo) & (cmd.q <= hi))
    back = ur5.tool_poses(cmd.q, model=cal.model)                       # round trip, calibrated model
    assert np.abs(back[:, :3, 3] - desired[:, :3, 3]).max() < 1e-9
    assert se3.rotation_error(back[:, :3, :3], desired[:, :3, :3]).max() < 1e-9
    reached = ur5.tool_poses(cmd.q, model=ex.model_true)                # the true robot
    err = np.linalg.norm(reached[:, :3, 3] - desired[:, :3, 3], axis=1)
    assert held.max() < 2e-5
    assert err.max() <= 1.5 * held.max() and np.sqrt(np.mean(err ** 2)) <= 2 * np.sqrt(np.mean(held ** 2))
    nominal = serial_ik(ur5, cal.nominal_model, desired)
    assert nominal.converged.all()
    reached = ur5.tool_poses(nominal.q, model=ex.model_true)
    err_nom = np.sqrt(np.mean(np.sum((reached[:, :3, 3] - desired[:, :3, 3]) ** 2, axis=1)))
    assert 0.5 * before["pos_rms_m"] < err_nom < 2 * before["pos_rms_m"]   # about the "before" error


def test_started_next_to_known_readings_it_gives_them_back(ur5):
    rng = np.random.default_rng(3)
    q = ur5.random_configurations(10, rng, margin=0.3)
    T = ur5.tool_poses(q)
    cmd = serial_ik(ur5, ur5.perturbed_model(ur5.zero()), T, q0=q + rng.normal(0, 0.02, q.shape))
    assert cmd.converged.all()
    np.testing.assert_allclose(cmd.q, q, atol=1e-6, rtol=0)   # 1e-10 pose tolerance, wrist conditioning


def test_position_targets_and_an_unreachable_pose(ur5):
    robot = SerialRobot.from_example_robot_data("ur5", tool_offset=TARGET)
    model = robot.perturbed_model(robot.zero())
    p = robot.tool_poses(robot.random_configurations(4, np.random.default_rng(5)), model=model)[:, :3, 3]
    p[2] += [5.0, 0.0, 0.0]                          # 5 m away: beyond the arm's reach
    cmd = serial_ik(robot, model, p_desired=p, restarts=3)
    assert cmd.converged.tolist() == [True, True, False, True]
    back = robot.tool_poses(cmd.q, model=model)[:, :3, 3]
    assert np.abs(back - p)[[0, 1, 3]].max() < 1e-9
    assert cmd.position_error[2] > 3.0 and np.all(np.isnan(cmd.rotation_error))
    lo, hi = joint_limits(robot, model)
    assert np.all((cmd.q >= lo) & (cmd.q <= hi))


def test_continuous_joints_and_a_target_frame():
    """kinova (3 continuous joints, cos/sin in Pinocchio): positions of a second target off the tip, on a
    perturbed model; plain Pinocchio forward kinematics of the commands gives them back."""
    import pinocchio as pin

    from iwr_calib.serial.load import load_serial
    from iwr_calib.serial.simulate import random_errors

    P = np.repeat(np.eye(4)[None], 2, axis=0)
    P[1, :3, 3] = [0.05, -0.03, 0.04]
    robot = load_serial("kinova", target_placements=P)
    model = robot.perturbed_model(random_errors(robot, np.random.default_rng(2)))
    frame = robot.target_frame_names()[1]
    q = robot.random_configurations(5, np.random.default_rng(6), margin=0.2)
    p = robot.target_poses(q, model=model)[:, 1, :3, 3]
    cmd = serial_ik(robot, model, p_desired=p, frame=frame)
    assert cmd.converged.all()
    lo, hi = joint_limits(robot, model)
    cont = np.array([k == "continuous" for k in robot.kinds])
    assert np.all((cmd.q >= lo) & (cmd.q <= hi)) and np.all(np.abs(cmd.q[:, cont]) <= np.pi)
    data, fid = model.createData(), model.getFrameId(frame)
    for qi, pi in zip(cmd.q, p):
        c = pin.neutral(model)
        for k, (i, nq) in enumerate(zip(robot.idx_q, robot.joint_nq)):
            c[i:i + nq] = [qi[k]] if nq == 1 else [np.cos(qi[k]), np.sin(qi[k])]
        pin.framesForwardKinematics(model, data, c)
        assert np.abs(data.oMf[fid].translation - pi).max() < 1e-9


# ----------------------------------------------------------------------------- the command line
@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    return ur5_sim(tmp_path_factory.mktemp("serial_comp"))


def urdf_limits():
    m = pin.buildModelFromUrdf(str(example_robot_urdf("ur5")))
    return np.array(m.lowerPositionLimit), np.array(m.upperPositionLimit)


def test_cli_commands_reach_the_true_robots_poses_nominal_ones_miss(sim, tmp_path, capsys):
    robot, ex, desired = sim.robot, sim.ex, sim.desired
    cal_path, val = sim.cal_path, sim.validation
    after, before = val["after"], val["before"]
    assert after["pos_rms_m"] < 60e-6 < 3e-4 < before["pos_rms_m"]         # the calibration worked
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "poses.csv", desired), "--calibration",
                       cal_path, "--out", tmp_path / "cmd.csv")
    assert rc == 0, err
    assert "compensated 12 of 12 tip poses" in out
    q = commands(tmp_path / "cmd.csv", robot.joint_names)
    lo, hi = urdf_limits()
    assert np.all((q >= lo) & (q <= hi))
    reached = plain_fk(ex.model_true, q, "tool0")                          # the TRUE robot
    e = np.linalg.norm(reached[:, :3, 3] - desired[:, :3, 3], axis=1)
    e_rot = se3.rotation_error(reached[:, :3, :3], desired[:, :3, :3])
    assert np.sqrt(np.mean(e ** 2)) < 2 * after["pos_rms_m"] and e.max() < 2 * after["pos_max_m"]
    assert np.sqrt(np.mean(e_rot ** 2)) < 2 * after["rot_rms_rad"]

    # nominal commands: the desired poses in the robot's base frame (the base registered as for "before")
    c = json.loads(cal_path.read_text())["base_registered"]
    B = se3.pose_from_position_quat(np.array(c["xyz"]), np.array(c["quat"]))
    rc, _, err = run(capsys, "compensate", write_poses(tmp_path / "nominal.csv", se3.inv(B) @ desired),
                     "--robot", sim.urdf, "--tip", "tool0", "--out", tmp_path / "nom.csv")
    assert rc == 0, err
    q_nom = commands(tmp_path / "nom.csv", robot.joint_names)
    assert np.all((q_nom >= lo) & (q_nom <= hi))
    reached = plain_fk(ex.model_true, q_nom, "tool0")
    e_nom = np.sqrt(np.mean(np.sum((reached[:, :3, 3] - desired[:, :3, 3]) ** 2, axis=1)))
    assert 0.5 * before["pos_rms_m"] < e_nom < 2 * before["pos_rms_m"]      # about the "before" error


def test_cli_target_1_positions_round_trip(sim, tmp_path, capsys):
    """Positions of target 1 only (3 equations, 6 joints: any solution within the limits)."""
    cal_path, desired = sim.cal_path, sim.desired
    pos = desired[6:, :3, 3]
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "pos.csv", p=pos, columns=["x1", "y1", "z1"]),
                       "--calibration", cal_path, "--out", tmp_path / "cmd_p.csv")
    assert rc == 0, err
    assert "compensated 6 of 6 target 1 positions (joint readings shoulder_pan_joint," in out
    rc, _, err = run(capsys, "predict", tmp_path / "cmd_p.csv", "--calibration", cal_path, "--out",
                     tmp_path / "pp.csv")
    back = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in read_csv(tmp_path / "pp.csv")])
    assert rc == 0 and np.abs(back - pos).max() < 1e-9


def test_cli_joint_columns_are_starting_readings(sim, tmp_path, capsys):
    robot = sim.robot
    rng = np.random.default_rng(4)
    q = robot.random_configurations(5, rng, margin=0.3)
    q[:, 2] = np.where(np.abs(q[:, 2]) < 0.5, 1.0, q[:, 2])              # away from the stretched-arm singularity
    T = plain_fk(robot.perturbed_model(robot.zero()), q, "tool0")        # nominal robot, world frame = M
    poses = write_poses(tmp_path / "poses.csv", T, start=q + rng.normal(0, 0.02, q.shape), start_names=robot.joint_names)
    rc, _, err = run(capsys, "compensate", poses, "--robot", "ur5", "--tip", "tool0", "--out", tmp_path / "c.csv")
    assert rc == 0, err
    np.testing.assert_allclose(commands(tmp_path / "c.csv", robot.joint_names), q, atol=1e-6, rtol=0)


def test_cli_a_pose_beyond_a_joint_limit_is_reported_not_clipped(sim, tmp_path, capsys):
    """A UR5 whose elbow may only move within +-0.5 rad: a pose with the elbow at 2 rad (every IK branch
    of a UR has the elbow at +-2 rad) is refused with the joint named."""
    robot = sim.robot
    text = example_robot_urdf("ur5").read_text()
    i = text.index('<joint name="elbow_joint"')
    j = text.index("<limit", i)
    k = text.index("/>", j)
    (tmp_path / "ur5_stiff.urdf").write_text(text[:j] + '<limit effort="150.0" lower="-0.5" upper="0.5" '
                                              'velocity="3.15"' + text[k:])
    stiff = load_serial(str(tmp_path / "ur5_stiff.urdf"), "tool0")
    q = np.array([[0.3, -1.0, 0.2, -1.0, 1.2, 0.4], [0.3, -1.0, 2.0, -1.0, 1.2, 0.4], [0.2, -1.1, -0.3, -1.2, 1.0, 0.5]])
    T = plain_fk(robot.perturbed_model(robot.zero()), q, "tool0")
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "poses.csv", T), "--robot",
                       tmp_path / "ur5_stiff.urdf", "--tip", "tool0", "--out", tmp_path / "cmd.csv")
    assert rc == 3, err
    assert "row 2: cannot be reached: needs elbow_joint = " in err and "outside its limits [-0.5, 0.5]" in err
    rows = read_csv(tmp_path / "cmd.csv")
    assert [r["poses_row"] for r in rows] == ["1", "3"]
    got = commands(tmp_path / "cmd.csv", stiff.joint_names)
    assert np.all(np.abs(got[:, 2]) <= 0.5)
    back = plain_fk(stiff.perturbed_model(stiff.zero()), got, "tool0")
    assert np.abs(back[:, :3, 3] - T[[0, 2], :3, 3]).max() < 1e-9


def test_cli_serial_bad_input_is_one_line_exit_2(sim, tmp_path, capsys):
    """The serial robots' own wording (what every family shares: ``test_compensate.py``)."""
    half = tmp_path / "half_quat.csv"
    half.write_text("x,y,z,qx,qy,qz\n0.3,0.1,0.4,0,0,0\n")
    rc, _, err = run(capsys, "compensate", half, "--robot", sim.urdf, "--tip", "tool0", "--out", tmp_path / "c.csv")
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "orientation columns qw are missing; give all of qx,qy,qz,qw or none" \
        in lines[0], err
    assert not (tmp_path / "c.csv").exists()


def test_cli_position_of_a_second_target_round_trip(tmp_path, capsys):
    """A calibration with two point targets (3 cm and 5 cm off the flange): commands for target 2's
    desired positions, ``predict`` gives them back in its x2,y2,z2 columns."""
    urdf = str(example_robot_urdf("ur5"))
    P = np.repeat(np.eye(4)[None], 2, axis=0)
    P[0, :3, 3], P[1, :3, 3] = [0.03, 0.0, 0.01], [0.0, -0.05, 0.02]
    truth = load_serial(urdf, "tool0", target_placements=P)
    ex = simulate_serial(truth, n_identification=30, n_validation=4, noise=None, seed=3)
    T = truth.target_poses(np.concatenate([ex.q_id, ex.q_va]), model=ex.model_true)
    write_serial_csv(tmp_path / "id.csv", truth, ex.q_id, T[:30, :, :3, 3])
    rc, _, err = run(capsys, "calibrate", tmp_path / "id.csv", "--robot", urdf, "--tip", "tool0", "--out",
                     tmp_path / "cal.json")
    assert rc == 0, err
    p = T[30:, 1, :3, 3]
    rc, out, err = run(capsys, "compensate", write_poses(tmp_path / "pos.csv", p=p, columns=["x2", "y2", "z2"]),
                       "--calibration", tmp_path / "cal.json", "--out", tmp_path / "cmd.csv")
    assert rc == 0 and "compensated 4 of 4 target 2 positions" in out, err
    frames = write_poses(tmp_path / "frames.csv", T[30:, 1], columns=["x2", "y2", "z2", "qx2", "qy2", "qz2", "qw2"])
    rc, _, err = run(capsys, "compensate", frames, "--calibration", tmp_path / "cal.json", "--out", tmp_path / "f.csv")
    assert rc == 2 and "target 2 is a point target, it has no orientation; give x2,y2,z2 only" in err
    rc, _, err = run(capsys, "predict", tmp_path / "cmd.csv", "--calibration", tmp_path / "cal.json", "--out",
                     tmp_path / "p.csv")
    rows = read_csv(tmp_path / "p.csv")
    back = np.array([[float(r[c]) for c in ("x2", "y2", "z2")] for r in rows])
    other = np.array([[float(r[c]) for c in ("x1", "y1", "z1")] for r in rows])
    assert rc == 0 and np.abs(back - p).max() < 1e-9
    assert np.linalg.norm(other - p, axis=1).min() > 0.01          # target 1 is elsewhere: the right frame moved


def test_cli_nominal_robot_takes_target_1_columns_as_the_tip(sim, tmp_path, capsys):
    """Without a calibration the nominal robot has one frame target, 1 = the tip: x1..qw1 columns
    give back the readings that made the poses by plain Pinocchio forward kinematics."""
    robot = sim.robot
    rng = np.random.default_rng(5)
    q = robot.random_configurations(3, rng, margin=0.3)
    q[:, 2] = np.where(np.abs(q[:, 2]) < 0.5, 1.0, q[:, 2])              # away from the stretched-arm singularity
    T = plain_fk(robot.perturbed_model(robot.zero()), q, "tool0")
    poses = write_poses(tmp_path / "poses.csv", T, start=q + rng.normal(0, 0.02, q.shape), start_names=robot.joint_names,
                        columns=["x1", "y1", "z1", "qx1", "qy1", "qz1", "qw1"])
    rc, out, err = run(capsys, "compensate", poses, "--robot", "ur5", "--tip", "tool0", "--out", tmp_path / "c.csv")
    assert rc == 0, err
    assert "compensated 3 of 3 target 1 poses" in out
    np.testing.assert_allclose(commands(tmp_path / "c.csv", robot.joint_names), q, atol=1e-6, rtol=0)
