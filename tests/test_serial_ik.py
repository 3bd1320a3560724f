"""Serial-robot compensation (:mod:`iwr_calib.deploy.serial_ik`) on the UR5 of example-robot-data.

* joint commands from the calibrated model, sent to the TRUE model (Pinocchio forward
  kinematics of the simulated truth), reach the desired poses to the calibration's held-out
  accuracy (300 further random configurations); nominal commands miss by about the "before"
  error; all commands within the joint limits; the calibrated model's forward kinematics of
  the commands returns the desired poses to 1e-9 m / 1e-9 rad;
* started next to known readings, the solver gives those readings back (a 6-DoF arm has
  isolated solutions); position targets; an unreachable pose is reported, the others solved;
* continuous joints (kinova) and a target frame off the tip: plain Pinocchio forward kinematics
  of the commands (cos/sin configuration built here) gives the desired positions back.
"""

from __future__ import annotations

import numpy as np
import pytest

from iwr_calib.deploy.serial_ik import joint_limits, serial_ik
from iwr_calib.model import se3
from iwr_calib.serial.chain import SerialRobot, calibrate_serial, simulate_serial, validate_serial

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
