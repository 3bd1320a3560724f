"""Validation statistics against hand-computed values (small data with a known answer).

``finite_rms``/``finite_max``/``summarize``/``pose_errors``/``before_after`` of
:mod:`iwr_calib.calibrate.validate`, the "before" registration included.  Expected numbers are
worked out by hand or with plain numpy on the test's own construction, never by calling the
same functions on both sides.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from iwr_calib.calibrate import validate as V
from iwr_calib.calibrate.objectives import Dataset
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def poses(robot):
    """Eight nominal configurations (readings and true tool poses, base = identity)."""
    return sample_configurations(robot.geometry, robot.ranges, 8, 3)


def test_finite_rms_and_max_by_hand():
    assert V.finite_rms([3.0, -4.0]) == pytest.approx(math.sqrt(12.5), rel=1e-15)
    assert V.finite_rms([1.0, 2.0, 2.0, np.nan, np.inf]) == pytest.approx(math.sqrt(3.0), rel=1e-15)
    assert V.finite_rms([-2.0]) == 2.0
    assert V.finite_max([-5.0, 2.0, np.inf, -np.inf, np.nan]) == 5.0
    assert V.finite_max([0.5, 1.5]) == 1.5
    assert V.finite_max([-0.5, -1.5]) == 1.5
    assert V.finite_rms([np.nan]) is None and V.finite_max([]) is None
    assert V.finite_rms(np.array([[1.0, 1.0], [1.0, 7.0]])) == pytest.approx(math.sqrt(13.0), rel=1e-15)


def test_summarize_by_hand():
    err = {"converged": np.array([True, True, False, True]),
           "legs": np.array([[1e-3, -1e-3, 0, 0, 0, 0], [0, 0, 2e-3, 0, 0, 0], [9.0] * 6, [0, 0, 0, 0, 0, -3e-3]]),
           "position": np.array([3e-4, 4e-4, 99.0, 0.0]),
           "rotation": np.array([1e-3, np.nan, 99.0, 2e-3])}
    s = V.summarize(err)
    assert s["n_poses"] == 4 and s["n_closed"] == 3
    # legs of the 3 closed poses: 18 values, squares sum 1 + 1 + 4 + 9 = 15 (mm^2)
    assert s["legs_rms_m"] == pytest.approx(1e-3 * math.sqrt(15 / 18), rel=1e-12)
    assert s["legs_max_m"] == pytest.approx(3e-3, rel=1e-15)
    assert s["pos_rms_m"] == pytest.approx(math.sqrt((9e-8 + 16e-8) / 3), rel=1e-12)
    assert s["pos_max_m"] == pytest.approx(4e-4, rel=1e-15)
    # the nan rotation (position-only pose) is left out: rms of 1 and 2 mrad
    assert s["rot_rms_rad"] == pytest.approx(math.sqrt(2.5) * 1e-3, rel=1e-12)
    assert s["rot_max_rad"] == pytest.approx(2e-3, rel=1e-15)
    assert set(V.KEYS) <= set(s)


def test_pose_errors_of_a_shifted_and_rotated_base(robot, poses):
    """Predicting with the base moved by d and turned by alpha about z: every position error is
    the displacement of the true point by that motion, every rotation error is alpha."""
    g = robot.geometry
    data = Dataset(q=poses.q, legs=poses.legs, T_M_T=poses.T_M_T)
    alpha, d = 2e-3, np.array([1e-3, -2e-3, 0.5e-3])
    Tb = np.eye(4)
    Tb[:3, :3] = [[math.cos(alpha), -math.sin(alpha), 0], [math.sin(alpha), math.cos(alpha), 0], [0, 0, 1]]
    Tb[:3, 3] = d
    e = V.pose_errors(g.copy(base=Tb), data)
    p = poses.T_M_T[:, :3, 3]
    expected = p @ Tb[:3, :3].T + d - p
    assert e["converged"].all()
    np.testing.assert_allclose(e["position_vectors"], expected, rtol=0, atol=1e-11)
    np.testing.assert_allclose(e["position"], np.linalg.norm(expected, axis=1), rtol=0, atol=1e-11)
    np.testing.assert_allclose(e["rotation"], alpha, rtol=0, atol=1e-10)
    # legs: model readings from the measured poses with the moved base, minus the readings
    H = K.carriage_poses(g, poses.q)
    A_M = np.einsum("ij,nkj->nki", Tb[:3, :3], np.einsum("nij,kj->nki", H[:, :3, :3], g.A) + H[:, None, :3, 3]) + d
    B_M = np.einsum("nij,kj->nki", poses.T_M_T[:, :3, :3], g.B) + poses.T_M_T[:, None, :3, 3]
    legs = np.linalg.norm(B_M - A_M, axis=2) - g.leg_offsets - poses.legs
    np.testing.assert_allclose(e["legs"], legs, rtol=0, atol=1e-12)
    assert np.max(np.abs(legs)) > 1e-4


def test_pose_errors_position_only(robot, poses):
    data = Dataset(q=poses.q, legs=poses.legs, position=poses.T_M_T[:, :3, 3] + [0, 0, 3e-4])
    e = V.pose_errors(robot.geometry, data)
    np.testing.assert_allclose(e["position"], 3e-4, rtol=1e-6)
    assert np.all(np.isnan(e["rotation"])) and np.all(np.isnan(e["legs"]))
    s = V.summarize(e)
    assert s["pos_rms_m"] == pytest.approx(3e-4, rel=1e-6) and s["rot_rms_rad"] is None and s["legs_rms_m"] is None


def _measured_in_M(poses, T_M_S):
    return T_M_S @ poses.T_M_T


def test_before_registers_the_base_and_after_uses_the_calibration(robot, poses):
    """Data of the nominal robot seen from a measurement frame 0.5 m away and 30 deg turned."""
    T_M_S = se3.exp6(np.array([0.5, -0.3, 0.2, 0.0, 0.0, math.radians(30)]))
    data = Dataset(q=poses.q, legs=poses.legs, T_M_T=_measured_in_M(poses, T_M_S))
    g = robot.geometry  # base = identity: 0.5 m off without registration
    out = V.before_after(g, g.copy(base=T_M_S), data)
    assert out["before"]["pos_max_m"] < 1e-9 and out["before"]["rot_max_rad"] < 1e-9
    assert out["before"]["legs_max_m"] < 1e-9
    assert out["after"]["pos_max_m"] < 1e-9
    raw = V.before_after(g, None, data, register=False)
    assert raw["after"] is None
    # without registration every pose is off by the frame offset: |T_M_S p - p| by hand
    p = poses.T_M_T[:, :3, 3]
    off = np.linalg.norm(p @ T_M_S[:3, :3].T + T_M_S[:3, 3] - p, axis=1)
    assert raw["before"]["pos_max_m"] == pytest.approx(off.max(), rel=1e-9)
    assert raw["before"]["pos_rms_m"] == pytest.approx(math.sqrt(np.mean(off**2)), rel=1e-9)
    assert raw["before"]["rot_max_rad"] == pytest.approx(math.radians(30), rel=1e-9)


def test_before_with_a_robot_error_is_the_registered_error(robot, poses):
    """A 1 mm leg offset error: 'before' is the nominal robot registered to the data, its
    position errors those of the nominal robot after the best rigid fit (scipy's Kabsch)."""
    from scipy.spatial.transform import Rotation

    g_true = robot.geometry.copy(leg_offsets=robot.geometry.leg_offsets + [1e-3, 0, 0, 0, 0, 0])
    T_M_S = se3.exp6(np.array([0.1, 0.2, -0.1, 0.05, 0.0, 0.3]))
    legs = K.leg_lengths(g_true, poses.q, poses.T_M_T)
    data = Dataset(q=poses.q, legs=legs, position=_measured_in_M(poses, T_M_S)[:, :3, 3])
    out = V.before_after(robot.geometry, None, data)
    fk = K.tool_poses(robot.geometry, poses.q, legs).T_M_T[:, :3, 3]
    meas = data.position
    rot, _ = Rotation.align_vectors(meas - meas.mean(0), fk - fk.mean(0))
    pred = rot.apply(fk - fk.mean(0)) + meas.mean(0)
    d = np.linalg.norm(pred - meas, axis=1)
    assert d.max() > 1e-4   # the error is visible after registration
    assert out["before"]["pos_rms_m"] == pytest.approx(math.sqrt(np.mean(d**2)), rel=1e-6)
    assert out["before"]["pos_max_m"] == pytest.approx(d.max(), rel=1e-6)


def test_pose_errors_against_reference_poses(robot, poses):
    """With ``reference`` (true poses) the errors are measured against those, not the measured ones."""
    rng = np.random.default_rng(2)
    measured = poses.T_M_T @ se3.exp6(rng.normal(0, 1e-3, (8, 6)))
    data = Dataset(q=poses.q, legs=poses.legs, T_M_T=measured)
    e = V.pose_errors(robot.geometry, data, reference=poses.T_M_T)
    assert e["converged"].all()
    np.testing.assert_allclose(e["position"], 0.0, atol=1e-11)
    np.testing.assert_allclose(e["rotation"], 0.0, atol=1e-10)
    np.testing.assert_allclose(e["legs"], 0.0, atol=1e-11)
    e_meas = V.pose_errors(robot.geometry, data)
    np.testing.assert_allclose(e_meas["position"], np.linalg.norm(measured[:, :3, 3] - poses.T_M_T[:, :3, 3], axis=1),
                               atol=1e-11)
    out = V.before_after(robot.geometry, robot.geometry, data, register=False, reference=poses.T_M_T)
    assert out["before"]["pos_max_m"] < 1e-10 and out["after"]["rot_max_rad"] < 1e-9
