"""The parameter -> geometry maps of the error models against independent constructions.

Finite-difference Jacobian tests (test_jacobians.py) cannot see a wrong map that is still
smooth (a DH matrix entry in the wrong place, a parameter slice shifted by one); here each
model's geometry is compared with a construction written from the definition:

* ``dh54``/``dh36``: carriage pose = base * prod_k [joint motion along/about z] Rz(theta_k) Tz(d_k)
  Tx(a_k) Rx(alpha_k) (Paul convention, thesis Ch. 3.1.2), rotations from scipy;
* ``full``: every placement right-multiplied by the matrix exponential of its twist (scipy expm);
* ``poe60``: a perturbed twist component turns/moves the joint axis to the normalised
  perturbed direction;
* all models: a hexapod parameter (A_i, B_i coordinate, leg offset) moves exactly its own
  coordinate by exactly its value.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.model import kinematics as K
from iwr_calib.model.robot import load_robot

Q = np.array([[0.0, 0.0, 0.0, 0.0], [0.3, 0.1, 0.7, -0.4], [0.6, 0.25, 2.0, 1.2]])


@pytest.fixture(scope="module")
def robots():
    return {"iwr": load_robot("iwr"), "thesis_dh": load_robot("thesis_dh")}


def _rz(t):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", t).as_matrix()
    return T


def _rx(t):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("x", t).as_matrix()
    return T


def _tz(d):
    T = np.eye(4)
    T[2, 3] = d
    return T


def _tx(a):
    T = np.eye(4)
    T[0, 3] = a
    return T


def _dh_carriage(base, table, kinds, q):
    """base * prod_k M_k(q_k) Rz(theta) Tz(d) Tx(a) Rx(alpha); table rows theta, d, a, alpha."""
    out = []
    for qi in q:
        T = base.copy()
        for k in range(4):
            th, d, a, al = table[k]
            T = T @ (_tz(qi[k]) if kinds[k] == "prismatic" else _rz(qi[k]))
            T = T @ _rz(th) @ _tz(d) @ _tx(a) @ _rx(al)
        out.append(T)
    return np.array(out)


def test_dh_matrix_is_the_paul_product():
    rng = np.random.default_rng(0)
    for th, d, a, al in rng.uniform(-2, 2, (5, 4)):
        np.testing.assert_allclose(EM._dh_matrix(th, d, a, al), _rz(th) @ _tz(d) @ _tx(a) @ _rx(al), atol=1e-15)
    batch = rng.uniform(-2, 2, (3, 4))
    got = EM._dh_matrix(batch[:, 0], batch[:, 1], batch[:, 2], batch[:, 3])
    assert got.shape == (3, 4, 4)


@pytest.mark.parametrize("name", ["dh54", "dh36"])
def test_dh_models_follow_the_dh_table(robots, name):
    robot = robots["thesis_dh"]
    em = EM.make_error_model(name, robot.geometry, robot.config)
    table = np.array([[r["theta"], r["d"], r["a"], r["alpha"]] for r in robot.config["carriage"]["dh"]])
    assert all(np.allclose(ax, [0, 0, 1]) for ax in robot.geometry.axes)
    g0 = em.geometry(em.zero())
    np.testing.assert_allclose(K.carriage_poses(g0, Q), _dh_carriage(robot.geometry.base, table, g0.kinds, Q),
                               atol=1e-12)
    # the nominal robot is the DH table
    np.testing.assert_allclose(K.carriage_poses(robot.geometry, Q), K.carriage_poses(g0, Q), atol=1e-12)
    col = {"theta": 0, "d": 1, "a": 2, "alpha": 3}
    for j, (link, axis) in enumerate(EM.DH_PARAMS):
        p = em.parameters[j]
        assert (p.element, p.kind, p.axis) == (link, "dh", axis)
        theta = em.zero()
        theta[j] = 3e-3
        t2 = table.copy()
        t2[int(link[4]) - 1, col[axis]] += 3e-3
        np.testing.assert_allclose(K.carriage_poses(em.geometry(theta), Q),
                                   _dh_carriage(robot.geometry.base, t2, g0.kinds, Q), atol=1e-12, err_msg=p.name)


def _hexapod_params(em):
    for j, p in enumerate(em.parameters):
        if p.kind == "point":
            yield j, p, ("A" if p.element[0] == "A" else "B"), (int(p.element[1]) - 1, "xyz".index(p.axis))
        elif p.kind == "offset" and p.element[0] == "l":
            yield j, p, "leg_offsets", (int(p.element[1]) - 1,)


@pytest.mark.parametrize("config,name", [("iwr", "full"), ("iwr", "poe60"), ("thesis_dh", "dh54"),
                                         ("thesis_dh", "dh36")])
def test_hexapod_parameters_move_only_their_coordinate(robots, config, name):
    robot = robots[config]
    em = EM.make_error_model(name, robot.geometry, robot.config)
    nom = em.geometry(em.zero())
    H0 = K.carriage_poses(nom, Q)
    seen = 0
    for j, p, field, where in _hexapod_params(em):
        theta = em.zero()
        theta[j] = 2.5e-4
        g = em.geometry(theta)
        for f in ("A", "B", "leg_offsets"):
            diff = np.asarray(getattr(g, f), float) - np.asarray(getattr(nom, f), float)
            expected = np.zeros_like(diff)
            if f == field:
                expected[where] = 2.5e-4
            np.testing.assert_allclose(diff, expected, rtol=0, atol=1e-16, err_msg=f"{p.name} {f}")
        np.testing.assert_allclose(K.carriage_poses(g, Q), H0, atol=1e-15, err_msg=p.name)
        seen += 1
    n_points = 36 if name != "dh36" else 18
    assert seen == n_points + 6


def test_full_model_placements_are_right_exponentials(robots):
    robot = robots["iwr"]
    em = EM.make_error_model("full", robot.geometry, robot.config)
    nom = robot.geometry

    def hat(xi):
        v, w = xi[:3], xi[3:]
        X = np.zeros((4, 4))
        X[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
        X[:3, 3] = v
        return X

    rng = np.random.default_rng(1)
    theta = rng.uniform(-1, 1, em.n) * 2e-3
    g = em.geometry(theta)
    np.testing.assert_allclose(g.base, nom.base @ expm(hat(theta[EM.T_BASE])), atol=1e-14)
    for k in range(4):
        np.testing.assert_allclose(g.placements[k], nom.placements[k] @ expm(hat(theta[EM.T_JOINT[k]])), atol=1e-14)
        assert g.joint_offsets[k] == pytest.approx(nom.joint_offsets[k] + theta[EM.T_OFFSET[k]], abs=1e-16)
    np.testing.assert_allclose(g.tip, nom.tip @ expm(hat(theta[EM.T_TIP])), atol=1e-14)
    np.testing.assert_allclose(g.A, nom.A + theta[EM.T_A].reshape(6, 3), atol=1e-16)
    np.testing.assert_allclose(g.B, nom.B + theta[EM.T_B].reshape(6, 3), atol=1e-16)
    names = [p.name for p in em.parameters]
    assert names[EM.T_OFFSET[2]] == "q3.offset" and names[EM.T_TIP.start] == "tip.placement.tx"
    assert names[EM.T_A.start + 4] == "A2.point.y" and names[EM.T_B.start] == "B1.point.x"
    assert names[EM.T_LEG.start + 5] == "l6.offset" and names[EM.T_JOINT[1].start + 3] == "q2.placement.rx"
    # tangent_between inverts apply_tangent
    np.testing.assert_allclose(EM.tangent_between(nom, g), theta, atol=1e-13)


def test_poe_twist_components_turn_the_joint_axes(robots):
    """A twist component perturbation tilts joint k's axis in S to normalise(w0 + delta)."""
    robot = robots["iwr"]
    em = EM.make_error_model("poe60", robot.geometry, robot.config)
    nom = robot.geometry
    g0 = em.geometry(em.zero())
    np.testing.assert_allclose(K.carriage_poses(g0, Q), K.carriage_poses(nom, Q), atol=1e-12)
    twists, frames0, _ = EM.poe_reference(nom)
    zero_q = np.zeros((1, 4))
    for j, p in enumerate(em.parameters):
        if p.kind != "twist" or p.axis[0] != ("v" if nom.kinds[int(p.element[1]) - 1] == "prismatic" else "w"):
            continue
        k = int(p.element[1]) - 1
        theta = em.zero()
        theta[j] = 4e-3
        g = em.geometry(theta)
        w_new = (twists[k, :3] if nom.kinds[k] == "prismatic" else twists[k, 3:]).copy()
        w_new["xyz".index(p.axis[1])] += 4e-3
        w_new /= np.linalg.norm(w_new)
        F = K.carriage_frames(g, zero_q)[k][0]        # joint k's frame at q = 0 (motion is zero)
        np.testing.assert_allclose(F[:3, :3] @ g.axes[k], w_new, atol=1e-12, err_msg=p.name)
