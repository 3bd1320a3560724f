"""Closed-form base registration, directly: Kabsch against scipy, trimming of one bad row.

The reference fit is scipy's ``Rotation.align_vectors`` (an independent Kabsch) on the test's
own point sets.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from iwr_calib.calibrate.registration import kabsch, register_base
from iwr_calib.errors import DataError
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations

T_TRUE = se3.exp6(np.array([0.4, -0.6, 0.25, 0.3, -0.2, 0.9]))


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def cfg(robot):
    return sample_configurations(robot.geometry, robot.ranges, 12, 7)


def _scipy_fit(src, dst):
    rot, _ = Rotation.align_vectors(dst - dst.mean(0), src - src.mean(0))
    T = np.eye(4)
    T[:3, :3] = rot.as_matrix()
    T[:3, 3] = dst.mean(0) - rot.apply(src.mean(0))
    return T


def test_kabsch_recovers_a_rigid_motion_and_matches_scipy():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(7, 3))
    dst = src @ T_TRUE[:3, :3].T + T_TRUE[:3, 3]
    np.testing.assert_allclose(kabsch(src, dst), T_TRUE, atol=1e-12)
    noisy = dst + rng.normal(0, 1e-2, dst.shape)
    T = kabsch(src, noisy)
    np.testing.assert_allclose(T, _scipy_fit(src, noisy), atol=1e-10)
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)   # proper rotation, never a reflection
    mirrored = src * [1, 1, -1]
    assert np.isclose(np.linalg.det(kabsch(src, mirrored)[:3, :3]), 1.0)


def test_kabsch_refuses_collinear_points():
    src = np.outer(np.arange(5.0), [1.0, 2.0, 3.0])
    with pytest.raises(DataError, match="collinear"):
        kabsch(src, src + 1.0)
    # three well-spread points are enough
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_allclose(kabsch(tri, tri @ T_TRUE[:3, :3].T + T_TRUE[:3, 3]), T_TRUE, atol=1e-12)


def test_register_base_exact(robot, cfg):
    meas = cfg.T_M_T[:, :3, 3] @ T_TRUE[:3, :3].T + T_TRUE[:3, 3]
    np.testing.assert_allclose(register_base(robot.geometry, cfg.q, cfg.legs, meas), T_TRUE, atol=1e-10)


@pytest.mark.parametrize("row", [0, 5, 11])
def test_one_gross_position_error_is_trimmed(robot, cfg, row):
    """A slipped reflector (8 mm) on one row: the frame is that of the other rows, exactly."""
    meas = cfg.T_M_T[:, :3, 3] @ T_TRUE[:3, :3].T + T_TRUE[:3, 3]
    meas[row] += [0.008, -0.003, 0.002]
    T = register_base(robot.geometry, cfg.q, cfg.legs, meas)
    np.testing.assert_allclose(T, T_TRUE, atol=1e-10)
    # the untrimmed least-squares frame would be off by ~ 8 mm / 12 (the independent fit says how much)
    plain = _scipy_fit(cfg.T_M_T[:, :3, 3], meas)
    assert np.linalg.norm(plain[:3, 3] - T_TRUE[:3, 3]) > 2e-4


def test_small_errors_are_not_trimmed(robot, cfg):
    """Errors below the 2 mm floor spread evenly: the result is the plain least-squares fit."""
    rng = np.random.default_rng(1)
    meas = cfg.T_M_T[:, :3, 3] @ T_TRUE[:3, :3].T + T_TRUE[:3, 3]
    meas += rng.normal(0, 1e-4, meas.shape)
    meas[3] += [0.0012, 0.0, 0.0]   # larger than 5 x the median residual, below 2 mm
    T = register_base(robot.geometry, cfg.q, cfg.legs, meas)
    np.testing.assert_allclose(T, _scipy_fit(cfg.T_M_T[:, :3, 3], meas), atol=1e-12)


def test_registration_uses_only_closable_poses(robot, cfg):
    """Readings that cannot be closed are ignored (not nan); fewer than 3 closable ones refuse."""
    meas = cfg.T_M_T[:, :3, 3] @ T_TRUE[:3, :3].T + T_TRUE[:3, 3]
    legs = cfg.legs.copy()
    legs[2, 0] += 0.5   # one leg 0.5 m longer: no pose closes it
    assert not K.tool_poses(robot.geometry, cfg.q, legs, raise_on_failure=False).converged[2]
    np.testing.assert_allclose(register_base(robot.geometry, cfg.q, legs, meas), T_TRUE, atol=1e-10)
    legs = cfg.legs[:3].copy()
    legs[0, 0] += 0.5
    with pytest.raises(DataError, match="only 2 poses"):
        register_base(robot.geometry, cfg.q[:3], legs, meas[:3])


def test_registration_ignores_the_geometry_base(robot, cfg):
    """register_base estimates T_M_S from S, whatever base the given geometry carries."""
    meas = cfg.T_M_T[:, :3, 3] @ T_TRUE[:3, :3].T + T_TRUE[:3, 3]
    g = robot.geometry.copy(base=se3.exp6(np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])))
    np.testing.assert_allclose(register_base(g, cfg.q, cfg.legs, meas), T_TRUE, atol=1e-10)
    fk = K.tool_poses(robot.geometry, cfg.q, cfg.legs).T_M_T[:, :3, 3]
    np.testing.assert_allclose(fk, cfg.T_M_T[:, :3, 3], atol=1e-11)
