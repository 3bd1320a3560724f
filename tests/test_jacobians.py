"""Every analytic objective Jacobian against central finite differences of its residuals.

Objectives: inverse (legs), forward with full poses, forward position-only; error models:
full, dh54, dh36, poe60; evaluated at a random NONZERO theta (the nominal point hides errors
that vanish with the perturbation, e.g. a rotation applied on the wrong side).  The finite
differences use only ``Objective.residuals`` and ``ErrorModel.geometry``: exact kinematics,
no linearisation shared with the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate import presets
from iwr_calib.calibrate.objectives import Dataset, Noise, Objective, adjoint, chain_jacobian
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations

# unequal weights, so that a Jacobian divided by the wrong standard deviation is caught
NOISE = Noise(leg=2e-6, position=5e-6, rotation=7e-6)


@pytest.fixture(scope="module")
def robots():
    return {"iwr": load_robot("iwr"), "thesis_dh": load_robot("thesis_dh")}


def _data(robot, geom, n=5, seed=0, position_only=False):
    """Readings of ``geom`` (the 'true' robot) at n random poses; measured poses perturbed by a
    few micrometres/microradians so that residuals (and rotation errors) are nonzero."""
    rng = np.random.default_rng(seed)
    cfg = sample_configurations(geom, robot.ranges, n, rng)
    T = cfg.T_M_T @ se3.exp6(rng.normal(0, 2e-4, (n, 6)))
    if position_only:
        return Dataset(q=cfg.q, legs=cfg.legs, position=T[:, :3, 3])
    return Dataset(q=cfg.q, legs=cfg.legs, T_M_T=T)


def _fd_jacobian(obj: Objective, em: EM.ErrorModel, theta: np.ndarray, h: np.ndarray) -> np.ndarray:
    pop = np.concatenate([theta + np.diag(h), theta - np.diag(h)])
    r = obj.residuals(em.geometry(pop))            # (2n, m), one row per population member
    n = len(theta)
    return ((r[:n] - r[n:]) / (2 * h[:, None])).T


def _theta(em, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, em.n) * presets.tolerances(em)


CASES = [(cfg, model, kind, po) for cfg, model in (("iwr", "full"), ("iwr", "poe60"), ("thesis_dh", "dh54"),
                                                   ("thesis_dh", "dh36"))
         for kind, po in (("inverse", False), ("forward", False), ("forward", True))]


@pytest.mark.parametrize("config,model,kind,position_only", CASES)
def test_objective_jacobian_matches_finite_differences(robots, config, model, kind, position_only):
    robot = robots[config]
    em = EM.make_error_model(model, robot.geometry, robot.config)
    theta = _theta(em, seed=len(model) + 3 * position_only)
    data = _data(robot, em.geometry(_theta(em, 99)), n=5, seed=1, position_only=position_only)
    obj = Objective(data, kind, NOISE)
    assert obj.position_only == position_only
    J = obj.jacobian(em, theta)
    assert J.shape == (obj.m, em.n) == (5 * (3 if position_only else 6), em.n)
    h = np.full(em.n, 1e-7)
    J_fd = _fd_jacobian(obj, em, theta, h)
    scale = np.max(np.abs(J_fd))
    assert scale > 1e3   # the residuals are weighted: entries of order 1/noise
    err = np.max(np.abs(J - J_fd), axis=0) / np.maximum(np.max(np.abs(J_fd), axis=0), 1e-3 * scale)
    worst = int(np.argmax(err))
    assert err[worst] < 1e-4, (em.parameters[worst].name, err[worst])


@pytest.mark.parametrize("kind,position_only", [("inverse", False), ("forward", False), ("forward", True)])
def test_full_tangent_jacobian_matches_finite_differences(robots, kind, position_only):
    """The 82-column tangent Jacobian at a geometry with nonzero joint offsets and a rotated base."""
    robot = robots["iwr"]
    g = robot.geometry.copy(joint_offsets=np.array([2e-3, -1.5e-3, 0.02, -0.03]),
                            base=se3.exp6(np.array([0.3, -0.2, 0.1, 0.2, -0.1, 0.4])))
    g = EM.apply_tangent(g, np.random.default_rng(5).uniform(-1, 1, EM.N_TANGENT) * 5e-4)
    data = _data(robot, g, n=4, seed=2, position_only=position_only)
    obj = Objective(data, kind, NOISE)
    J = obj.tangent_jacobian(g)
    h = 1e-7
    pop = np.concatenate([np.eye(EM.N_TANGENT) * h, -np.eye(EM.N_TANGENT) * h])
    r = obj.residuals(EM.apply_tangent(g, pop))
    J_fd = ((r[:EM.N_TANGENT] - r[EM.N_TANGENT:]) / (2 * h)).T
    scale = np.max(np.abs(J_fd))
    np.testing.assert_allclose(J, J_fd, rtol=0, atol=2e-5 * scale)


def test_chain_jacobian_is_the_right_twist_of_H(robots):
    """chain_jacobian columns are d log(T_M_H(0)^-1 T_M_H(delta)) / d delta (finite differences)."""
    g = robots["iwr"].geometry.copy(joint_offsets=np.array([1e-3, 2e-3, 0.05, -0.02]))
    q = np.array([[0.3, 0.2, 0.4, -0.3], [0.1, 0.5, -0.6, 0.2]])
    G = chain_jacobian(g, q)
    H0 = K.carriage_poses(g, q)
    h = 1e-7
    for j in range(EM.N_CHAIN):
        d = np.zeros(EM.N_TANGENT)
        d[j] = h
        xp = se3.log6(se3.inv(H0) @ K.carriage_poses(EM.apply_tangent(g, d), q))
        xm = se3.log6(se3.inv(H0) @ K.carriage_poses(EM.apply_tangent(g, -d), q))
        np.testing.assert_allclose(G[:, :, j], (xp - xm) / (2 * h), rtol=0, atol=1e-6, err_msg=str(j))


def test_adjoint_maps_twists_like_conjugation():
    """Ad(T) xi is the twist of T exp(xi) T^-1 (first order), closed form check."""
    rng = np.random.default_rng(3)
    T = se3.exp6(rng.normal(size=6))
    xi = rng.normal(size=6) * 1e-7
    lhs = se3.log6(T @ se3.exp6(xi) @ se3.inv(T))
    np.testing.assert_allclose(lhs, adjoint(T) @ xi, rtol=1e-5, atol=1e-18)


def test_error_model_tangent_jacobian_is_its_geometry_derivative(robots):
    """tangent_jacobian maps d theta to the full tangent between geometry(theta) and geometry(theta + d)."""
    robot = robots["iwr"]
    for name, r in (("poe60", robot), ("dh54", robots["thesis_dh"]), ("dh36", robots["thesis_dh"])):
        em = EM.make_error_model(name, r.geometry, r.config)
        theta = _theta(em, 4)
        Tj = em.tangent_jacobian(theta)
        d = np.random.default_rng(6).normal(size=em.n) * 1e-8
        lhs = EM.tangent_between(em.geometry(theta), em.geometry(theta + d))
        np.testing.assert_allclose(lhs, Tj @ d, rtol=0, atol=1e-6 * np.max(np.abs(Tj @ d)))
