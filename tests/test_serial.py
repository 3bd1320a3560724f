"""Serial-robot calibration (iwr_calib.serial.chain) on the UR5 of example-robot-data.

What is checked, and against what:

* the perturbed Pinocchio model against an independent product of exponentials (numpy only);
* the analytic identification Jacobian against central differences, at a nonzero parameter
  vector (so the exp6/log3 right Jacobians matter), full pose and position only, UR5 and a
  synthetic chain with unaligned revolute and prismatic joints;
* the ranks against Mooring's count 4R + 2P + 6 (full pose) and its position-only variant;
* noise-free recovery (held-out poses to 1e-9 m, identifiable combinations, exact recovery
  when the truth lies in the identifiable subspace), the noisy case against the noise level,
  outlier rejection and user errors.

Why the UR5 numbers are what they are (54 parameters = 6 base + 6 x 7 joint + 6 tool):

* full pose, rank 30 = 4 x 6 + 6: the base is not separable from the first joint placement
  (6), and for every revolute joint the three perturbations that commute with its rotation (the
  offset, a rotation about the axis, a translation along it) are absorbed by the next placement
  (or the tool): 6 + 6 x 3 = 24 dropped.
* position only, measured point off the last axis, rank 27 = 30 - 3: the tool orientation is
  not measured.
* position only at ``tool0``, rank 25: ``tool0`` lies on the wrist_3 axis (0.0823 m along it),
  so at the nominal geometry joint 6 does not move the measured point: tilting the wrist_3 axis
  about that point (2 directions) is invisible on top of the 3 tool rotations.  The rank is not
  constant around the nominal (27 once the point is off the axis by the simulated errors), so
  the fit is accurate below the noise but not exact: mount the target off the flange axis.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from iwr_calib.model import se3
from iwr_calib.errors import ConfigError, DataError, UserError
from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.serial.chain import (ROUNDOFF, SerialObjective, SerialRobot, analyse_serial, base_parameter_values,
                              calibrate_serial, random_errors, simulate_serial, validate_serial)

TARGET = se3.exp6(np.array([0.05, 0.03, 0.04, 0.0, 0.0, 0.0]))   # a reflector 7 cm off the flange axis


@pytest.fixture(scope="module")
def ur5():
    return SerialRobot.from_example_robot_data("ur5")


@pytest.fixture(scope="module")
def ur5_target():
    return SerialRobot.from_example_robot_data("ur5", tool_offset=TARGET)


def _chain_model() -> pin.Model:
    """A 3R + 1P chain: R (z), R (unaligned axis), P (x), R (unaligned axis), tool off every axis."""
    m = pin.Model()
    R = pin.rpy.rpyToMatrix
    j1 = m.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.3])), "j1")
    j2 = m.addJoint(j1, pin.JointModelRevoluteUnaligned(np.array([0.0, 0.6, 0.8])),
                    pin.SE3(R(0.1, 0.2, 0.3), np.array([0.2, 0.0, 0.1])), "j2")
    j3 = m.addJoint(j2, pin.JointModelPX(), pin.SE3(R(-0.2, 0.1, 0.0), np.array([0.4, 0.05, 0.0])), "j3")
    j4 = m.addJoint(j3, pin.JointModelRevoluteUnaligned(np.array([1.0, 0.0, 0.0])),
                    pin.SE3(R(0.0, 0.3, -0.1), np.array([0.1, 0.0, 0.02])), "j4")
    m.lowerPositionLimit = np.array([-2.5, -1.5, 0.0, -3.0])
    m.upperPositionLimit = np.array([2.5, 1.5, 0.3, 3.0])
    m.addFrame(pin.Frame("flange", j4, pin.SE3(np.eye(3), np.array([0.05, 0.1, 0.02])), pin.FrameType.OP_FRAME))
    return m


@pytest.fixture(scope="module")
def chain():
    return SerialRobot.from_model(_chain_model(), "flange", name="rrpr")


def _fd_jacobian(obj, theta, h=1e-7):
    J = np.zeros((obj.m, len(theta)))
    for i in range(len(theta)):
        e = np.zeros(len(theta))
        e[i] = h
        J[:, i] = (obj.residuals(theta + e) - obj.residuals(theta - e)) / (2 * h)
    return J


# ------------------------------------------------------------------------------ model and Jacobian
def test_perturbed_model_is_an_exact_product_of_exponentials(chain):
    rng = np.random.default_rng(1)
    theta = random_errors(chain, rng, 5e-3, 0.05)      # large errors: a first-order model would show
    base = se3.exp6(np.array([1.0, -0.5, 0.2, 0.3, -0.1, 0.7]))
    q = chain.random_configurations(5, rng)
    T = chain.tool_poses(q, theta, base)
    for i in range(len(q)):
        X = base @ se3.exp6(theta[chain.s_base])
        for k, j in enumerate(chain.joint_ids):
            S = chain.motion[j]
            X = X @ chain.joint_placements[k].homogeneous @ se3.exp6(theta[chain.s_joint[k]]) \
                @ se3.exp6((q[i, k] + theta[chain.i_offset[k]]) * S)
        X = X @ chain.tool_placement.homogeneous @ se3.exp6(theta[chain.s_tool])
        np.testing.assert_allclose(T[i], X, rtol=0, atol=1e-13)


@pytest.mark.parametrize("robot_name", ["ur5", "chain"])
@pytest.mark.parametrize("position_only", [False, True])
def test_jacobian_matches_finite_differences(request, robot_name, position_only):
    robot = request.getfixturevalue(robot_name)
    rng = np.random.default_rng(2)
    theta = 3 * random_errors(robot, rng)
    base = se3.exp6(np.array([2.0, 0.5, -0.3, 0.05, -0.1, 2.1]))
    q = robot.random_configurations(12, rng)
    T = robot.tool_poses(q, rng.normal(0, 1e-3, robot.n_parameters), base)   # "measured": off the model
    kw = {"p_meas": T[:, :3, 3]} if position_only else {"T_meas": T}
    obj = SerialObjective(robot, q, noise=Noise(position=1e-5, rotation=2e-5), base=base, **kw)
    J = obj.jacobian(theta)
    J_fd = _fd_jacobian(obj, theta)
    scale = np.abs(J).max()
    np.testing.assert_allclose(J, J_fd, rtol=0, atol=1e-7 * scale)
    # the offset columns are Pinocchio's LOCAL frame Jacobian (no placement perturbation at q)
    _, G = robot.tool_jacobian(q[:1], theta, base)
    m = robot.perturbed_model(theta, base)
    d = m.createData()
    Jl = pin.computeFrameJacobian(m, d, q[0], robot.tool_id, pin.LOCAL)
    np.testing.assert_allclose(G[0][:, robot.i_offset], Jl, rtol=0, atol=1e-12)


# ------------------------------------------------------------------------------ identifiability
def _nominal_ident(robot, n=40, position_only=False, seed=3):
    ex = simulate_serial(robot, n_identification=n, n_validation=1, noise=None, seed=seed,
                         theta_true=robot.zero())
    kw = {"p_meas": ex.p_id} if position_only else {"T_meas": ex.T_id}
    obj = SerialObjective(robot, ex.q_id, base=ex.base_true, **kw)
    return analyse_serial(obj.jacobian(robot.zero()), robot.parameters), obj


def test_rank_full_pose_is_mooring(ur5):
    ident, _ = _nominal_ident(ur5)
    assert ur5.n_parameters == 54
    assert ident.rank == 4 * 6 + 6 == 30
    dropped = {ur5.parameters[i].name for i in ident.dropped}
    assert {f"base.placement.{a}" for a in ("tx", "ty", "tz", "rx", "ry", "rz")} <= dropped
    # per joint: exactly the three perturbations that commute with its rotation
    for j, name in zip(ur5.joint_ids, ur5.joint_names):
        axis = "xyz"[int(np.argmax(np.abs(ur5.motion[j][3:])))]
        assert {n for n in dropped if n.startswith(name + ".")} == \
            {f"{name}.placement.t{axis}", f"{name}.placement.r{axis}", f"{name}.offset"}
    assert len(ident.descriptions()) == 24


def test_rank_position_only(ur5, ur5_target):
    ident, obj = _nominal_ident(ur5_target, position_only=True)
    assert ident.rank == 30 - 3 == 27                                  # tool orientation not measured
    assert ident.parameters == ur5_target.parameters                   # real parameters, not proxies
    assert {f"tool.placement.r{a}" for a in "xyz"} <= {ur5_target.parameters[i].name for i in ident.dropped}

    ident0, obj0 = _nominal_ident(ur5, position_only=True)
    assert ident0.rank == 25                                           # tool0 lies on the wrist_3 axis
    J = obj0.jacobian(ur5.zero())
    norms = np.linalg.norm(J, axis=0)
    k = ur5.joint_names.index("wrist_3_joint")
    assert norms[ur5.i_offset[k]] < ROUNDOFF * norms.max()            # joint 6 does not move tool0
    # ... at the nominal only: with the true errors the point is off the axis and the rank is 27
    ex = simulate_serial(ur5, n_identification=40, n_validation=1, noise=None, seed=3)
    obj_t = SerialObjective(ur5, ex.q_id, p_meas=ex.p_id, base=ex.base_true)
    assert analyse_serial(obj_t.jacobian(ex.theta_true), ur5.parameters).rank == 27


def test_rank_with_prismatic_and_locked_joints(chain, ur5):
    ident, _ = _nominal_ident(chain)
    assert ident.rank == 4 * 3 + 2 * 1 + 6 == 20
    ident_p, _ = _nominal_ident(chain, position_only=True)
    assert ident_p.rank == 20 - 3
    five = SerialRobot.from_urdf(_ur5_urdf(), "tool0", joints=ur5.joint_names[:5],
                                 q_locked=np.full(6, 0.3))
    assert five.n_joints == 5 and five.nq == 5
    assert _nominal_ident(five)[0].rank == 4 * 5 + 6


def _ur5_urdf() -> str:
    import example_robot_data

    return example_robot_data.load("ur5").urdf


# ------------------------------------------------------------------------------ calibration
def test_noise_free_recovery_full_pose(ur5):
    ex = simulate_serial(ur5, n_identification=50, n_validation=30, noise=None, seed=4)
    cal = calibrate_serial(ur5, ex.q_id, T_meas=ex.T_id)                 # base registered by Kabsch
    assert cal.fit["registered_base"] and cal.identifiability.rank == 30
    v = validate_serial(ur5, ex.q_va, T_meas=ex.truth_va, calibration=cal)
    assert v["after"]["pos_max_m"] < 1e-9 and v["after"]["rot_max_rad"] < 1e-9
    assert v["before"]["pos_rms_m"] > 5e-4
    np.testing.assert_allclose(cal.predict(ex.q_va), ex.truth_va, rtol=0, atol=1e-9)

    # with the true base given, parameters are comparable: the identifiable combinations
    # theta_I - N_I theta_D agree to second order in the errors (~1e-6 for 1e-3 errors) ...
    cal_b = calibrate_serial(ur5, ex.q_id, T_meas=ex.T_id, base=ex.base_true, reject_outliers=False)
    ident = cal_b.identifiability
    assert np.all(cal_b.theta[ident.dropped] == 0)
    err = base_parameter_values(ident, cal_b.theta) - base_parameter_values(ident, ex.theta_true)
    assert np.abs(err).max() < 1e-2 * np.abs(ex.theta_true).max()
    # ... and a truth inside the identifiable subspace is recovered exactly
    th = ex.theta_true.copy()
    th[ident.dropped] = 0.0
    ex2 = simulate_serial(ur5, n_identification=50, n_validation=1, noise=None, seed=4, theta_true=th)
    cal2 = calibrate_serial(ur5, ex2.q_id, T_meas=ex2.T_id, base=ex2.base_true, reject_outliers=False)
    np.testing.assert_allclose(cal2.theta, th, rtol=0, atol=1e-10)


def test_noise_free_recovery_position_only(ur5_target, ur5):
    ex = simulate_serial(ur5_target, n_identification=50, n_validation=30, noise=None, seed=5)
    cal = calibrate_serial(ur5_target, ex.q_id, p_meas=ex.p_id)
    assert cal.position_only and cal.identifiability.rank == 27
    v = validate_serial(ur5_target, ex.q_va, p_meas=ex.truth_va[:, :3, 3], calibration=cal)
    assert v["after"]["pos_max_m"] < 1e-9
    # tool0 (on the wrist_3 axis): not exact (see the module docstring), still far below the noise
    ex0 = simulate_serial(ur5, n_identification=50, n_validation=30, noise=None, seed=5)
    cal0 = calibrate_serial(ur5, ex0.q_id, p_meas=ex0.p_id)
    v0 = validate_serial(ur5, ex0.q_va, p_meas=ex0.truth_va[:, :3, 3], calibration=cal0)
    assert cal0.identifiability.rank == 25 and v0["after"]["pos_rms_m"] < 3e-6


def test_noisy_calibration_reaches_the_noise_level(ur5):
    noise = LASER_TRACKER
    ex = simulate_serial(ur5, n_identification=60, n_validation=40, noise=noise, seed=6)
    cal = calibrate_serial(ur5, ex.q_id, T_meas=ex.T_id, noise=noise)
    level = np.sqrt(3) * noise.position                  # rms of a 3-D error with sigma per axis
    assert 0.7 < cal.fit["reduced_chi2"] < 1.4
    assert not cal.outliers
    meas = validate_serial(ur5, ex.q_va, T_meas=ex.T_va, calibration=cal)
    truth = validate_serial(ur5, ex.q_va, T_meas=ex.truth_va, calibration=cal)
    assert 0.8 * level < meas["after"]["pos_rms_m"] < 1.3 * level
    assert truth["after"]["pos_rms_m"] < 0.5 * level     # the model itself is better than one measurement
    assert meas["after"]["pos_rms_m"] < 1e-2 * meas["before"]["pos_rms_m"]
    assert meas["after"]["rot_rms_rad"] < 1e-2 * meas["before"]["rot_rms_rad"]
    ident = cal.identifiability.identifiable
    assert np.all(np.isfinite(cal.std[ident])) and np.all(np.isnan(np.delete(cal.std, ident)))
    assert np.all(cal.std[ident] < 1e-4)


def test_outlier_is_rejected(ur5):
    ex = simulate_serial(ur5, n_identification=50, n_validation=20, noise=LASER_TRACKER, seed=7)
    T = ex.T_id.copy()
    T[11, :3, 3] += np.array([4e-4, -3e-4, 2e-4])
    cal = calibrate_serial(ur5, ex.q_id, T_meas=T)
    assert [o["index"] for o in cal.outliers] == [11]
    assert cal.fit["n_used"] == 49
    v = validate_serial(ur5, ex.q_va, T_meas=ex.truth_va, calibration=cal)
    assert v["after"]["pos_rms_m"] < 3e-6


# ------------------------------------------------------------------------------ user errors
def test_user_errors(ur5):
    with pytest.raises(ConfigError, match="tool frame 'nope'"):
        SerialRobot.from_example_robot_data("ur5", tool_frame="nope")
    q = ur5.random_configurations(20, np.random.default_rng(0))
    T = ur5.tool_poses(q)
    with pytest.raises(DataError, match="columns"):
        calibrate_serial(ur5, q[:, :4], T_meas=T)
    with pytest.raises(UserError, match="not both"):
        calibrate_serial(ur5, q, T_meas=T, p_meas=T[:, :3, 3])
    with pytest.raises(DataError, match="need at least"):
        calibrate_serial(ur5, q[:6], p_meas=T[:6, :3, 3])
    with pytest.raises(DataError, match="T_meas must be"):
        calibrate_serial(ur5, q, T_meas=T[:5])
    with pytest.raises(UserError, match="does not exist"):
        SerialRobot.from_urdf("/nonexistent/robot.urdf")
    for err in (ConfigError, DataError):
        assert issubclass(err, UserError)
