"""Behaviour at the edges: forward kinematics at the workspace boundary, sphere-intersection
tolerance, observability indices against their textbook formulas.

"converged" must mean what it says: the leg residual of the returned pose, recomputed here by
inverse kinematics, is below the tolerance; a pose reported as not converged really does not
close the legs.  The sphere miss is checked where it has a closed form (three equal spheres on
an equilateral triangle: miss = circumradius - radius).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from iwr_calib.calibrate.errormodels import drop_preference
import pytest

from iwr_calib.calibrate.identifiability import analyse, observability_indices
from iwr_calib.calibrate.parameters import Parameter
from iwr_calib.errors import ClosureError, DataError
from iwr_calib.measure import wires as W
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


# ----------------------------------------------------------------------------- FK at the boundary
def _boundary_sweep(robot, n=40):
    """One pose whose leg 1 is stretched from reachable to unreachable in n steps."""
    g = robot.geometry
    q = np.tile([0.1, 0.2, 0.3, -0.2], (n, 1))
    T = K.carriage_poses(g, q) @ g.home @ se3.exp6(np.array([0.01, -0.02, 0.08, 0.05, 0.0, 0.1]))
    legs = K.leg_lengths(g, q, T)
    legs[:, 0] += np.linspace(0.0, 0.6, n)
    return g, q, legs


def test_converged_is_the_leg_residual(robot):
    g, q, legs = _boundary_sweep(robot)
    res = K.tool_poses(g, q, legs, raise_on_failure=False)
    with np.errstate(all="ignore"):
        indep = np.max(np.abs(K.leg_lengths(g, q, res.T_M_T) - legs), axis=1)
    assert res.converged[0] and not res.converged[-1]           # the sweep crosses the boundary
    assert 0 < res.converged.sum() < len(res.converged)
    assert np.all(indep[res.converged] < 1e-10)
    assert np.all(~(indep[~res.converged] < 1e-10))              # not converged: legs really not closed
    # the reported residual is the largest leg error of the returned platform pose
    ok = np.isfinite(indep)
    np.testing.assert_allclose(res.residual[ok], indep[ok], rtol=1e-6, atol=1e-13)
    # converged poses are proper rigid transforms
    R = res.T_M_T[res.converged, :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    with pytest.raises(ClosureError, match=r"did not converge for \d+ pose\(s\)"):
        K.tool_poses(g, q, legs)
    K.tool_poses(g, q[res.converged], legs[res.converged])   # the closable ones do not raise


def test_converged_follows_the_tolerance(robot):
    """With few iterations the residual is still large: converged is decided by tol."""
    g, q, legs = _boundary_sweep(robot, n=3)
    legs = legs[:1].copy()
    q = q[:1]
    legs += 0.01  # far from the home start
    one = K.tool_poses(g, q, legs, max_iter=2, raise_on_failure=False)
    err = float(one.residual[0])
    assert err > 1e-9
    assert K.tool_poses(g, q, legs, max_iter=2, tol=err, raise_on_failure=False).converged[0]
    assert not K.tool_poses(g, q, legs, max_iter=2, tol=err / 20, raise_on_failure=False).converged[0]
    full = K.tool_poses(g, q, legs)
    assert full.converged[0] and full.residual[0] <= 1e-11
    assert full.iterations > 2


def test_non_finite_readings_never_converge(robot):
    g, q, legs = _boundary_sweep(robot, n=3)
    legs[1, 2] = np.nan
    q[2, 0] = np.inf
    with np.errstate(all="ignore"):
        res = K.tool_poses(g, q, legs, raise_on_failure=False)
    assert list(res.converged) == [True, False, False]


def test_warm_start_reaches_the_same_pose(robot):
    g, q, legs = _boundary_sweep(robot, n=5)
    cold = K.tool_poses(g, q, legs, raise_on_failure=False)
    ok = cold.converged
    warm = K.tool_poses(g, q[ok], legs[ok], cold.T_M_T[ok] @ se3.exp6(np.full(6, 1e-3)))
    np.testing.assert_allclose(warm.T_M_T, cold.T_M_T[ok], atol=1e-10)


# ----------------------------------------------------------------------------- sphere tolerance
def _equilateral(circumradius, miss):
    ang = 2 * np.pi * np.arange(3) / 3
    C = circumradius * np.column_stack([np.cos(ang), np.sin(ang), np.zeros(3)]) + [0.1, -0.2, 0.3]
    return C, np.full(3, circumradius - miss)


@pytest.mark.parametrize("miss", [1e-7, 3e-6, 2e-4])
def test_sphere_miss_at_the_tolerance_edge(miss):
    C, r = _equilateral(0.4, miss)
    p = W.trilaterate(C, r, 1, tol=miss * (1 + 1e-6))           # just inside: clamped to the centre plane
    np.testing.assert_allclose(p, C.mean(0), atol=1e-12)
    with pytest.raises(DataError, match="do not intersect") as ei:
        W.trilaterate(C, r, 1, tol=miss * (1 - 1e-6))
    reported = float(re.search(r"miss up to ([0-9.e+-]+) m", str(ei.value)).group(1))
    assert reported == pytest.approx(miss, rel=2e-3)
    # meeting spheres are never a miss, whatever the tolerance
    C, r = _equilateral(0.4, -miss)
    p = W.trilaterate(C, r, -1, tol=0.0)
    np.testing.assert_allclose(np.linalg.norm(C - p, axis=1), r, atol=1e-12)
    assert p[2] < 0.3


def test_default_sphere_tolerance_is_ten_micrometres():
    C, r = _equilateral(0.4, 0.99e-5)
    W.trilaterate(C, r, 1)
    C, r = _equilateral(0.4, 1.01e-5)
    with pytest.raises(DataError):
        W.trilaterate(C, r, 1)


def test_wire_pose_tolerance_edge():
    """pose_from_wires accepts a sphere miss up to ws.intersection_tol and refuses beyond."""
    ws = W.load_wire_system()
    T0 = np.eye(4)
    T0[:3, 3] = [0.0, 0.0, -0.45]
    r = W.wire_lengths(ws, T0)
    np.testing.assert_allclose(W.pose_from_wires(ws, r), T0, atol=1e-12)
    bad = r.copy()
    bad[0] *= 0.8   # wire 1 too short: the spheres of the trilaterations miss each other
    with pytest.raises(DataError, match="miss each other by up to"):
        W.pose_from_wires(ws, bad)
    # widen the tolerance just beyond each reported miss until every step passes
    tol = ws.intersection_tol
    for _ in range(6):
        try:
            T = W.pose_from_wires(dataclasses.replace(ws, intersection_tol=tol), bad)
            break
        except DataError as err:
            miss = float(re.search(r"up to ([0-9.e+-]+) mm", str(err)).group(1)) * 1e-3
            assert "inconsistent wire lengths at row(s) 0" in str(err) and miss > tol
            tol = miss * 1.001
    assert np.all(np.isfinite(T)) and tol > ws.intersection_tol
    with pytest.raises(DataError, match="inconsistent wire lengths at row"):
        W.pose_from_wires(dataclasses.replace(ws, intersection_tol=miss * 0.999), bad)


# ----------------------------------------------------------------------------- observability
def _hadamard_jacobian(s, m=10, seed=0):
    """J = U diag(s) H / 2 with U orthonormal (m x 4) and H the 4x4 Hadamard matrix: every column
    has norm sqrt(mean(s^2)), so the column-scaled J has singular values s / sqrt(mean(s^2))."""
    H = np.array([[1, 1, 1, 1], [1, -1, 1, -1], [1, 1, -1, -1], [1, -1, -1, 1]], dtype=float) / 2
    U, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(m, 4)))
    return U @ np.diag(s) @ H


def test_observability_indices_textbook():
    s = np.array([4.0, 2.0, 1.0, 0.5])
    m = 10
    o = observability_indices(s[::-1], m)       # any order
    assert o["O1"] == pytest.approx((4 * 2 * 1 * 0.5) ** 0.25 / math.sqrt(m), rel=1e-14)   # Borm & Menq
    assert o["O2"] == pytest.approx(0.5 / 4, rel=1e-14)                                  # 1/condition
    assert o["O3"] == pytest.approx(0.5, rel=1e-14)                                      # min singular value
    assert o["O4"] == pytest.approx(0.5**2 / 4, rel=1e-14)                               # noise amplification
    assert o["O5"] == pytest.approx(1 / (1 / 4 + 1 / 2 + 1 + 2), rel=1e-14)
    assert observability_indices(np.array([1.0, 0.0]), m) == {k: 0.0 for k in ("O1", "O2", "O3", "O4", "O5")}
    assert observability_indices(np.zeros(0), m)["O1"] == 0.0


def test_analyse_on_a_jacobian_with_known_singular_values():
    s = np.array([4.0, 2.0, 1.0, 0.5])
    J = _hadamard_jacobian(s) * [1.0, 1e3, 1e-3, 7.0]      # column scaling must not matter
    params = tuple(Parameter(f"A{i}", "point", "x") for i in range(1, 5))
    ident = analyse(J, params)
    sc = s / math.sqrt(np.mean(s**2))
    np.testing.assert_allclose(ident.singular_values, sc, rtol=1e-12)
    assert ident.rank == 4 and ident.dropped == [] and ident.identifiable == [0, 1, 2, 3]
    assert ident.condition_number == pytest.approx(8.0, rel=1e-12)
    o = ident.observability
    assert o["O1"] == pytest.approx(np.prod(sc) ** 0.25 / math.sqrt(10), rel=1e-12)
    assert o["O2"] == pytest.approx(sc[-1] / sc[0], rel=1e-12)
    assert o["O3"] == pytest.approx(sc[-1], rel=1e-12)
    assert o["O4"] == pytest.approx(sc[-1] ** 2 / sc[0], rel=1e-12)
    assert o["O5"] == pytest.approx(1 / np.sum(1 / sc), rel=1e-12)
    np.testing.assert_allclose(ident.column_norms, math.sqrt(np.mean(s**2)) * np.array([1.0, 1e3, 1e-3, 7.0]),
                               rtol=1e-12)


def test_analyse_rank_deficient_names_the_dependency():
    """Column 3 = 2 x column 1 (physical units): moving it by 1 is matched by -2 of the other;
    the one held at nominal is chosen by the fixed preference (A before B, then legs)."""
    rng = np.random.default_rng(2)
    J = rng.normal(size=(12, 3))
    J = np.column_stack([J, 2.0 * J[:, 0]])
    params = (Parameter("B1", "point", "x"), Parameter("B1", "point", "y"), Parameter("l1", "offset"),
              Parameter("A1", "point", "x"))
    ident = analyse(J, params, order=drop_preference)
    assert ident.rank == 3 and ident.dropped == [3] and ident.identifiable == [0, 1, 2]
    np.testing.assert_allclose(ident.null_space[:, 0], [-2.0, 0.0, 0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(J @ ident.null_space, 0.0, atol=1e-12)
    assert ident.singular_values[-1] < 1e-12 and len(ident.singular_values) == 4
    text = ident.descriptions()
    assert len(text) == 1 and "A1.point.x is not separable from +2 x B1.point.x" in text[0]
    # a zero column has no effect at all, and is dropped before anything else
    J0 = np.column_stack([J[:, :3], np.zeros(12)])
    z = analyse(J0, params, order=drop_preference)
    assert z.dropped == [3] and z.rank == 3 and "has no effect" in z.descriptions()[0]


def test_drop_preference_order():
    """Of two parameters with the same effect, the one earlier in the documented preference is
    held at nominal: tip < carriage offsets (q1, q2 before q3, q4) < carriage placements (later
    joints first) < base < A_i < B_i < leg offsets."""
    order = [Parameter("tip", "placement", "tx"), Parameter("q1", "offset"), Parameter("q3", "offset"),
             Parameter("q4", "placement", "tx"), Parameter("q1", "placement", "tx"),
             Parameter("base", "placement", "tx"), Parameter("A2", "point", "x"), Parameter("B2", "point", "x"),
             Parameter("l2", "offset")]
    col = np.random.default_rng(3).normal(size=(9, 1))
    other = np.random.default_rng(4).normal(size=(9, 2))
    for i in range(len(order) - 1):
        for a, b in ((i, i + 1), (i + 1, i)):     # whatever the column order
            params = (order[a], order[b], Parameter("B5", "point", "y"), Parameter("B5", "point", "z"))
            J = np.column_stack([col, 3.0 * col, other])
            ident = analyse(J, params, order=drop_preference)
            held = params[ident.dropped[0]]
            assert ident.rank == 3 and held == order[i], (order[i], order[i + 1], held)


def test_collinear_effector_points_are_refused(tmp_path):
    from pathlib import Path

    from iwr_calib.errors import ConfigError

    src = Path(__file__).resolve().parent.parent / "robots" / "config" / "wires_thesis.yaml"
    text = src.read_text()
    old = "  P_e2: [-0.10392, -0.060, 0.064511]"
    assert old in text
    p = tmp_path / "w.yaml"
    p.write_text(text.replace(old, "  P_e2: [0.0, 0.0, 0.064511]"))     # midpoint of P_e1 P_e3
    with pytest.raises(ConfigError, match="collinear"):
        W.load_wire_system(p)
    p.write_text(text.replace(old, "  P_e2: [0.001, 0.0, 0.064511]"))   # 1 mm off the line: fine
    assert W.load_wire_system(p).effector_points[1, 0] == 0.001


def test_uniform_wire_rounding_sigma(tmp_path):
    """sigma of a uniform rounding error of half width h is 2h / sqrt(12)."""
    from pathlib import Path

    src = Path(__file__).resolve().parent.parent / "robots" / "config" / "wires_thesis.yaml"
    text = src.read_text()
    old = "  sigma: 2.886751345948129e-06\n"
    assert old in text
    p = tmp_path / "w.yaml"
    p.write_text(text.replace(old, "").replace("half_width: 5.0e-6", "half_width: 3.0e-5"))
    assert W.load_wire_system(p).sigma_r == pytest.approx(6.0e-5 / math.sqrt(12.0), rel=1e-12)
