"""Serial-robot compensation (:mod:`iwr_calib.deploy.serial_ik`) on the UR5 of example-robot-data.

* joint commands from the calibrated model, sent to the TRUE model (Pinocchio forward
  kinematics of the simulated truth), reach the desired poses to the calibration's held-out
  accuracy (300 further random configurations); nominal commands miss by about the "before"
  error; all commands within the joint limits; the calibrated model's forward kinematics of
  the commands returns the desired poses to 1e-9 m / 1e-9 rad;
* started next to known readings, the solver gives those readings back (a 6-DoF arm has
  isolated solutions); position targets; an unreachable pose is reported, the others solved.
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
