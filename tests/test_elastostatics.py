"""The elastostatic model (iwr_calib.model.elastostatics, stiffness, cylinders) against independent
computations.

* Eq. 26 against a hand computation (plain arithmetic on the issue's cylinder data); its
  derivatives against central differences;
* the actuated twists against central differences of the forward kinematics;
* first order: the loaded pose against the thesis' Eq. 23 (carriage, G lambda^-1 G^T F) plus
  Eq. 27 (hexapod, K^-1 W with K = H^T K_cyl H), with G and H from central differences of
  ``tool_poses`` and ``leg_lengths`` (no code of the model), on random workspace configurations;
* the Jacobians w.r.t. s and the readings against central differences; the neglected geometry
  term (the change of the joint loads with the geometry) bounded at 3 kN and 1 mm;
* zero load gives today's kinematics bit for bit; 3 kN gives deflections of the issue's size;
* the ``stiffness`` block of the robot configs.
SI units throughout.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import yaml

from iwr_calib.errors import ConfigError, DataError
from iwr_calib.model import elastostatics as E
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model import workspace as WS
from iwr_calib.model.config import CONFIG_DIR, validate_config
from iwr_calib.model.cylinders import CylinderSpec, cylinder_stiffness
from iwr_calib.model.robot import load_robot, load_robot_from_dict
from iwr_calib.model.stiffness import StiffnessSpec, joint_compliances, s_from_stiffness, stiffness_from_s


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def poses(robot):
    return WS.sample_configurations(robot.geometry, robot.ranges, 24, seed=11)


def _body_difference(T_ref, T_plus, T_minus, h):
    """Central difference of poses as body twists of ``T_ref``."""
    return (se3.log6(se3.inv(T_ref) @ T_plus) - se3.log6(se3.inv(T_ref) @ T_minus)) / (2 * h)


def _random_wrench(rng, n, force, moment):
    d = rng.normal(size=(n, 3))
    m = rng.normal(size=(n, 3))
    return np.hstack([force * d / np.linalg.norm(d, axis=1, keepdims=True),
                      moment * m / np.linalg.norm(m, axis=1, keepdims=True)])


# ------------------------------------------------------------------------------------ Eq. 26


def test_eq26_against_a_hand_computation():
    # stroke 0.1 m of 0.25 m; bore 63 mm, rod 36 mm, V_h = 0.2 L, B_w 2.2 GPa, B_c 15 GPa, B_h 0.7 GPa
    A1 = math.pi * 0.063 ** 2 / 4                    # 3.11725e-3 m^2
    A2 = math.pi * (0.063 ** 2 - 0.036 ** 2) / 4     # 2.09936e-3 m^2
    D1 = (A1 * 0.1 + 2e-4) / 2.2e9 + A1 * 0.1 / 15e9 + 2e-4 / 0.7e9
    D2 = (A2 * 0.15 + 2e-4) / 2.2e9 + A2 * 0.15 / 15e9 + 2e-4 / 0.7e9
    hand = A1 ** 2 / D1 + A2 ** 2 / D2
    assert hand == pytest.approx(2.6175e7, rel=2e-4)  # 1.8025e7 + 8.150e6 N/m, worked on paper
    got = cylinder_stiffness(np.array([0.1]), 0.7e9, CylinderSpec()).k
    assert got[0] == pytest.approx(hand, rel=1e-14)
    # the end strokes: only the dead volume on one side
    k0 = cylinder_stiffness(np.array(0.0), 0.7e9, CylinderSpec()).k
    D1 = 2e-4 / 2.2e9 + 2e-4 / 0.7e9
    D2 = (A2 * 0.25 + 2e-4) / 2.2e9 + A2 * 0.25 / 15e9 + 2e-4 / 0.7e9
    assert float(k0) == pytest.approx(A1 ** 2 / D1 + A2 ** 2 / D2, rel=1e-14)


def test_eq26_derivatives_against_central_differences():
    cyl = CylinderSpec()
    x = np.linspace(0.0, 0.25, 11)
    B = np.linspace(0.2e9, 2.0e9, 11)
    res = cylinder_stiffness(x, B, cyl)
    hB, hx = 1e3, 1e-7
    fd_B = (cylinder_stiffness(x, B + hB, cyl).k - cylinder_stiffness(x, B - hB, cyl).k) / (2 * hB)
    xi = np.clip(x, hx, 0.25 - hx)   # central differences inside the stroke
    fd_x = (cylinder_stiffness(xi + hx, B, cyl).k - cylinder_stiffness(xi - hx, B, cyl).k) / (2 * hx)
    np.testing.assert_allclose(res.dk_dhose, fd_B, rtol=1e-7)
    np.testing.assert_allclose(cylinder_stiffness(xi, B, cyl).dk_dstroke, fd_x, rtol=1e-6)
    assert np.all(res.dk_dhose > 0)           # a stiffer hose, a stiffer leg


def test_strokes_outside_the_cylinder_are_refused_naming_pose_and_leg():
    legs = np.full((3, 6), 0.45)
    legs[2, 4] = 0.6001
    with pytest.raises(DataError, match=r"pose 2 .*l5 = 0\.6001") as err:
        joint_compliances(legs, None, StiffnessSpec())
    assert "\n" not in str(err.value)
    with pytest.raises(DataError, match="outside"):
        cylinder_stiffness(np.array([-0.01]), 0.7e9, CylinderSpec())
    # the ends themselves (and a reading rounded past them by less than 1 um) are fine, not clipped
    c_end = cylinder_stiffness(np.array([0.25, 0.25 + 5e-7]), 0.7e9, CylinderSpec()).k
    assert c_end[0] != c_end[1]


# ------------------------------------------------------------------------------- parametrization


def test_compliances_of_s_and_their_derivative():
    spec = StiffnessSpec()
    rng = np.random.default_rng(3)
    legs = rng.uniform(0.36, 0.59, (5, 6))
    s = rng.uniform(-0.4, 0.6, 10)
    c, dc = joint_compliances(legs, s, spec)
    c0, _ = joint_compliances(legs, None, spec)
    np.testing.assert_allclose(c[:, :4], np.tile((1 + s[:4]) / np.array([5e7, 4e7, 2e7, 1e7]), (5, 1)), rtol=1e-15)
    k = cylinder_stiffness(legs - 0.35, 0.7e9 / (1 + s[4:]), spec.cylinder).k
    np.testing.assert_allclose(c[:, 4:], 1 / k, rtol=1e-15)
    assert np.array_equal(c0[:, 4:], 1 / cylinder_stiffness(legs - 0.35, 0.7e9, spec.cylinder).k)
    h = 1e-6
    for j in range(10):
        e = np.zeros(10)
        e[j] = h
        fd = (joint_compliances(legs, s + e, spec)[0] - joint_compliances(legs, s - e, spec)[0]) / (2 * h)
        np.testing.assert_allclose(dc[:, j], fd[:, j], rtol=1e-7)
        assert np.all(np.delete(fd, j, axis=1) == 0)          # diagonal
    assert np.all(dc[:, 4:] > 0)   # more air (larger s), a softer leg


def test_s_and_physical_values_round_trip_with_std():
    spec = StiffnessSpec(carriage=np.array([6e7, 3e7, 2.5e7, 0.8e7]), hose_bulk=np.linspace(0.5e9, 1.0e9, 6))
    s = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.1, 0.2, 0.0, 1.0, -0.5])
    std = np.linspace(0.01, 0.1, 10)
    v = stiffness_from_s(s, spec, std)
    np.testing.assert_allclose(v.carriage, spec.carriage / (1 + s[:4]), rtol=1e-15)
    np.testing.assert_allclose(1 / v.hose_bulk, (1 + s[4:]) / spec.hose_bulk, rtol=1e-15)
    back, back_std = s_from_stiffness(v.carriage, v.hose_bulk, spec, v.carriage_std, v.hose_bulk_std)
    np.testing.assert_allclose(back, s, atol=1e-14)
    np.testing.assert_allclose(back_std, std, rtol=1e-12)
    # first order: std of lambda = |d lambda / d s| std of s (central difference of the map)
    h = 1e-7
    for j in range(10):
        e = np.zeros(10)
        e[j] = h
        vp, vm = stiffness_from_s(s + e, spec), stiffness_from_s(s - e, spec)
        slope = (np.concatenate([vp.carriage, vp.hose_bulk]) - np.concatenate([vm.carriage, vm.hose_bulk]))[j] / (2 * h)
        assert np.concatenate([v.carriage_std, v.hose_bulk_std])[j] == pytest.approx(abs(slope) * std[j], rel=1e-6)
    with pytest.raises(DataError, match="q2"):
        stiffness_from_s(np.array([0, -1.0, 0, 0, 0, 0, 0, 0, 0, 0]), spec)
    with pytest.raises(DataError, match="l3"):
        s_from_stiffness(spec.carriage, [1e9, 1e9, -1e9, 1e9, 1e9, 1e9], spec)


# ------------------------------------------------------------------------------------- twists


@pytest.mark.parametrize("name", ["iwr", "thesis_dh"])
def test_actuated_twists_against_central_differences(name):
    rob = load_robot(name)
    g = rob.geometry
    poses = WS.sample_configurations(g, rob.ranges, 16, seed=12)
    fk0 = K.tool_poses(g, poses.q, poses.legs)
    r0 = poses.readings()
    Z = E.actuated_twists(g, poses.q, poses.legs)
    h = 1e-6
    for j in range(10):
        e = np.zeros(10)
        e[j] = h
        Tp = K.tool_poses(g, (r0 + e)[:, :4], (r0 + e)[:, 4:], fk0.T_M_T).T_M_T
        Tm = K.tool_poses(g, (r0 - e)[:, :4], (r0 - e)[:, 4:], fk0.T_M_T).T_M_T
        np.testing.assert_allclose(Z[:, :, j], _body_difference(fk0.T_M_T, Tp, Tm, h), rtol=0, atol=5e-9,
                                   err_msg=f"reading {j}")


# ---------------------------------------------------------------------------- the contract


def test_zero_load_is_todays_kinematics_bit_for_bit(robot, poses):
    g = robot.geometry
    for T0 in (None, poses.T_M_T):
        today = K.tool_poses(g, poses.q, poses.legs, T0)
        loaded = E.loaded_tool_poses(g, poses.q, poses.legs, np.zeros(6), np.full(10, 0.3), robot.stiffness, T0)
        for name in ("T_M_T", "T_H_T", "converged", "residual"):
            assert np.array_equal(getattr(loaded, name), getattr(today, name)), name
    # mixed: the unloaded rows stay bit for bit, the loaded ones move
    W = np.zeros((poses.n, 6))
    W[::2, 2] = -3000.0
    today = K.tool_poses(g, poses.q, poses.legs)
    loaded = E.loaded_tool_poses(g, poses.q, poses.legs, W)
    assert np.array_equal(loaded.T_M_T[1::2], today.T_M_T[1::2])
    assert np.all(np.linalg.norm(loaded.T_M_T[::2, :3, 3] - today.T_M_T[::2, :3, 3], axis=1) > 1e-5)
    # zero-load rows are not checked against the stroke (today's results whatever the readings)
    legs = poses.legs.copy()
    legs[1, 0] = 0.349
    state = E.loaded_readings(g, poses.q, legs, W)
    assert np.array_equal(state.legs[1], legs[1])
    legs[0, 0] = 0.349
    with pytest.raises(DataError, match="pose 0"):
        E.loaded_readings(g, poses.q, legs, W)


def test_joints_yield_in_the_direction_of_the_load(robot, poses):
    """Each joint moves by c_j tau_j with tau_j = twist_j . W, so the load does positive work."""
    g = robot.geometry
    W = _random_wrench(np.random.default_rng(4), poses.n, 3000.0, 100.0)
    state = E.loaded_readings(g, poses.q, poses.legs, W, None, robot.stiffness)
    dr = np.hstack([state.q, state.legs]) - poses.readings()
    np.testing.assert_allclose(dr, state.compliance * np.einsum("naj,na->nj", state.twists, W), rtol=0,
                               atol=1e-15)   # (r + dr) - r rounds at 1e-16 m
    loaded = E.loaded_tool_poses(g, poses.q, poses.legs, W, state=state)
    work = np.einsum("na,na->n", se3.log6(se3.inv(poses.T_M_T) @ loaded.T_M_T), W)
    assert np.all(work > 0)


def test_first_order_is_eqs_23_and_27_built_independently(robot, poses):
    """Eq. 23 (G lambda^-1 G^T F) + Eq. 27 (K^-1 W, K = H^T K_cyl H) from central differences.

    Tolerance: the loaded pose is the exact kinematics at the yielded readings, so it differs from
    the first order by the curvature of the kinematics over the yield, |d|^2 / (lever ~0.1 m):
    with 10 N (|d| ~ 10 um) that is ~1e-9 of 1e-5, a relative 1e-4 at most (seen: ~4e-6).  The
    central differences (h = 1e-6) add ~1e-10 relative.  Doubling the load must multiply the
    discrepancy by about four (second order, not a model difference).
    """
    g, spec = robot.geometry, robot.stiffness
    q, legs, T0 = poses.q, poses.legs, K.tool_poses(robot.geometry, poses.q, poses.legs).T_M_T
    n, h = poses.n, 1e-6
    G = np.zeros((n, 6, 4))                 # body twist of T per unit carriage reading, legs held
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        G[:, :, j] = _body_difference(T0, K.tool_poses(g, q + e, legs, T0).T_M_T,
                                      K.tool_poses(g, q - e, legs, T0).T_M_T, h)
    H = np.zeros((n, 6, 6))                 # d legs / d body twist of T, carriage held
    for a in range(6):
        e = np.zeros(6)
        e[a] = h
        H[:, :, a] = (K.leg_lengths(g, q, T0 @ se3.exp6(e)) - K.leg_lengths(g, q, T0 @ se3.exp6(-e))) / (2 * h)
    A1, A2 = math.pi * 0.063 ** 2 / 4, math.pi * (0.063 ** 2 - 0.036 ** 2) / 4
    x = legs - 0.350
    k_cyl = (A1 ** 2 / ((A1 * x + 2e-4) / 2.2e9 + A1 * x / 15e9 + 2e-4 / 0.7e9)
             + A2 ** 2 / ((A2 * (0.25 - x) + 2e-4) / 2.2e9 + A2 * (0.25 - x) / 15e9 + 2e-4 / 0.7e9))
    lam = np.array([5e7, 4e7, 2e7, 1e7])
    Kmat = np.swapaxes(H, 1, 2) @ (k_cyl[:, :, None] * H)
    W10 = _random_wrench(np.random.default_rng(7), n, 10.0, 1.0)
    errors = []
    for W in (W10, 2 * W10):
        eq23 = np.einsum("nij,j,nkj,nk->ni", G, 1 / lam, G, W)
        eq27 = np.linalg.solve(Kmat, W[..., None])[..., 0]
        loaded = E.loaded_tool_poses(g, q, legs, W, None, spec).T_M_T
        d = se3.log6(se3.inv(T0) @ loaded)
        err = np.abs(d - eq23 - eq27).max(axis=1)
        assert np.all(err <= 1e-4 * np.abs(d).max(axis=1)), (err / np.abs(d).max(axis=1)).max()
        errors.append(err)
    ratio = errors[1] / errors[0]
    print(f"first order at 10 N: largest discrepancy {errors[0].max():.3g}; doubling the load multiplies it by "
          f"{np.median(ratio):.3g} (median)")
    assert 3.0 < np.median(ratio) < 5.0, np.median(ratio)


def test_deflections_of_3kN_are_of_the_issues_size(robot):
    """3 kN in a random direction at T's origin, nominal stiffness, 200 workspace poses.

    The issue's independent model: 50-500 um and 0.2-1 mrad.  Seen (seed 1): position min 62,
    median 298, max 474 um; rotation min 0.095, median 0.63, max 1.06 mrad (the extremes of the
    rotation fall outside the issue's range; the defaults are not tuned to it)."""
    g = robot.geometry
    cfg = WS.sample_configurations(g, robot.ranges, 200, seed=1)
    W = _random_wrench(np.random.default_rng(0), cfg.n, 3000.0, 0.0)
    T0 = K.tool_poses(g, cfg.q, cfg.legs).T_M_T
    T = E.loaded_tool_poses(g, cfg.q, cfg.legs, W, None, robot.stiffness).T_M_T
    dp = np.linalg.norm(T[:, :3, 3] - T0[:, :3, 3], axis=1) * 1e6
    dr = se3.rotation_error(T0[:, :3, :3], T[:, :3, :3]) * 1e3
    print(f"3 kN: position {dp.min():.3g} / {np.median(dp):.3g} / {dp.max():.3g} um, "
          f"rotation {dr.min():.3g} / {np.median(dr):.3g} / {dr.max():.3g} mrad (min / median / max)")
    assert 50 <= np.min(dp) and np.max(dp) <= 500
    assert 0.2 <= np.median(dr) <= 1.0 and 0.05 <= np.min(dr) and np.max(dr) <= 1.5


# ---------------------------------------------------------------------------------- Jacobians


@pytest.fixture(scope="module")
def loaded_case(robot, poses):
    rng = np.random.default_rng(2)
    W = _random_wrench(rng, poses.n, 3000.0, 100.0)
    s = rng.uniform(-0.3, 0.3, 10)
    return W, s, E.loaded_jacobians(robot.geometry, poses.q, poses.legs, W, s, robot.stiffness)


def test_jacobian_wrt_s_against_central_differences(robot, poses, loaded_case):
    W, s, jac = loaded_case
    g, spec, TL = robot.geometry, robot.stiffness, loaded_case[2].poses.T_M_T
    h = 1e-4
    for j in range(10):
        e = np.zeros(10)
        e[j] = h
        fd = _body_difference(TL, E.loaded_tool_poses(g, poses.q, poses.legs, W, s + e, spec).T_M_T,
                              E.loaded_tool_poses(g, poses.q, poses.legs, W, s - e, spec).T_M_T, h)
        scale = np.abs(jac.s[:, :, j]).max()
        assert scale > 1e-6                         # every parameter moves the tool (m or rad per unit s)
        np.testing.assert_allclose(jac.s[:, :, j], fd, rtol=0, atol=1e-6 * scale, err_msg=f"s_{j}")


def test_jacobian_wrt_readings_against_central_differences(robot, poses, loaded_case):
    """Exact: Z_L (I + diag(dc/dr tau) + diag(c) dtau/dr).  Without the last two terms (Z_L alone)
    the error would be ~1e-2 (the legs' compliance changes with the stroke); with them 1e-9."""
    W, s, jac = loaded_case
    g, spec, TL = robot.geometry, robot.stiffness, jac.poses.T_M_T
    r0 = poses.readings()
    h = 1e-6
    for j in range(10):
        e = np.zeros(10)
        e[j] = h
        rp, rm = r0 + e, r0 - e
        fd = _body_difference(TL, E.loaded_tool_poses(g, rp[:, :4], rp[:, 4:], W, s, spec).T_M_T,
                              E.loaded_tool_poses(g, rm[:, :4], rm[:, 4:], W, s, spec).T_M_T, h)
        np.testing.assert_allclose(jac.readings[:, :, j], fd, rtol=0, atol=5e-9, err_msg=f"reading {j}")
        if j >= 2:   # q3, q4 and the legs: the load terms are seen (q1, q2 translate everything)
            assert np.abs(jac.loaded_twists[:, :, j] - fd).max() > 1e-5


def _perturbed(geom, rng, mm=1e-3, mrad=1e-3):
    P = geom.placements.copy()
    P[:, :3, 3] += rng.uniform(-mm, mm, (4, 3))
    tip = geom.tip.copy()
    tip[:3, 3] += rng.uniform(-mm, mm, 3)
    offsets = geom.joint_offsets + np.r_[rng.uniform(-mm, mm, 2), rng.uniform(-mrad, mrad, 2)]
    return geom.copy(placements=P, tip=tip, joint_offsets=offsets, A=geom.A + rng.uniform(-mm, mm, (6, 3)),
                     B=geom.B + rng.uniform(-mm, mm, (6, 3)), leg_offsets=geom.leg_offsets + rng.uniform(-mm, mm, 6))


def test_neglected_geometry_term_is_bounded(robot):
    """The geometry Jacobian's exact part is the kinematics' tangent at the LOADED readings with
    the joint loads tau held; neglected is the change of tau with the geometry.  Its effect at
    3 kN (random direction) and 1 mm / 1 mrad geometry errors, 100 poses, 3 geometries: seen
    5.2-9.9 um and 19-31 urad at most, a few per cent of the ~300 um deflection and a median 0.1 %
    of what the geometry errors themselves move the tool (mm); it slows a Gauss-Newton step, it
    does not move the fixed point (the residuals are exact)."""
    g, spec = robot.geometry, robot.stiffness
    cfg = WS.sample_configurations(g, robot.ranges, 100, seed=3)
    rng = np.random.default_rng(5)
    W = _random_wrench(rng, cfg.n, 3000.0, 0.0)
    state = E.loaded_readings(g, cfg.q, cfg.legs, W, None, spec)          # tau of the nominal geometry
    worst = []
    for _ in range(3):
        g2 = _perturbed(g, rng)
        exact = E.loaded_tool_poses(g2, cfg.q, cfg.legs, W, None, spec).T_M_T
        tau_held = K.tool_poses(g2, state.q, state.legs).T_M_T
        moved = K.tool_poses(g, state.q, state.legs).T_M_T
        neglected = np.linalg.norm(exact[:, :3, 3] - tau_held[:, :3, 3], axis=1)
        geometric = np.linalg.norm(tau_held[:, :3, 3] - moved[:, :3, 3], axis=1)
        rot = se3.rotation_error(exact[:, :3, :3], tau_held[:, :3, :3])
        worst.append((neglected.max(), rot.max(), np.median(neglected / geometric)))
        assert neglected.max() < 15e-6 and rot.max() < 60e-6
        assert np.median(neglected / geometric) < 0.01
    print("neglected geometry term: max position um, rotation urad, median share of the geometric effect:",
          [(round(float(a) * 1e6, 2), round(float(b) * 1e6, 1), round(float(c), 4)) for a, b, c in worst])


# ------------------------------------------------------------------------------------- config


def _raw(name):
    return yaml.safe_load((CONFIG_DIR / f"{name}.yaml").read_text())


def test_configs_carry_the_documented_defaults():
    for name in ("iwr", "thesis_dh"):
        rob = load_robot(name)
        ref = StiffnessSpec()
        assert np.array_equal(rob.stiffness.carriage, [5e7, 4e7, 2e7, 1e7])
        assert np.array_equal(rob.stiffness.hose_bulk, np.full(6, 0.7e9))
        assert rob.stiffness.cylinder == ref.cylinder == CylinderSpec(0.063, 0.036, 2e-4, 2.2e9, 15e9, 0.35, 0.25)
    cfg = _raw("iwr")
    del cfg["stiffness"]
    out = validate_config(cfg, "x.yaml")
    assert "stiffness" not in out
    rob = load_robot_from_dict(cfg, "x.yaml")
    assert np.array_equal(rob.stiffness.carriage, StiffnessSpec().carriage)


def test_a_config_block_changes_the_robots_stiffness():
    cfg = _raw("iwr")
    cfg["stiffness"] = {"carriage": {"q3": 3.0e7}, "hose_bulk_modulus": [0.5e9, 0.6e9, 0.7e9, 0.8e9, 0.9e9, 1.0e9],
                        "cylinder": {"dead_volume": 1.0e-4}}
    rob = load_robot_from_dict(cfg, "x.yaml")
    assert np.array_equal(rob.stiffness.carriage, [5e7, 4e7, 3e7, 1e7])
    assert np.array_equal(rob.stiffness.hose_bulk, [0.5e9, 0.6e9, 0.7e9, 0.8e9, 0.9e9, 1.0e9])
    assert rob.stiffness.cylinder.dead_volume == 1e-4 and rob.stiffness.cylinder.bore == 0.063
    assert rob.with_geometry(rob.geometry).stiffness is rob.stiffness


BAD_STIFFNESS = [
    ({"carriage": {"q1": -5.0e7}}, "stiffness.carriage.q1"),
    ({"carriage": {"q1": "5e7"}}, "stiffness.carriage.q1"),
    ({"carriage": {"q5": 1.0}}, "stiffness.carriage"),
    ({"carriage": [5e7, 4e7, 2e7, 1e7]}, "stiffness.carriage"),
    ({"hose_bulk_modulus": [0.7e9] * 5}, "stiffness.hose_bulk_modulus"),
    ({"hose_bulk_modulus": 0.7}, "stiffness.hose_bulk_modulus"),
    ({"hose_bulk_modulus": float("nan")}, "stiffness.hose_bulk_modulus"),
    ({"cylinder": {"bore": 63.0}}, "stiffness.cylinder.bore"),
    ({"cylinder": {"rod": 0.07}}, "stiffness.cylinder"),
    ({"cylinder": {"dead_volume": 0.2}}, "stiffness.cylinder.dead_volume"),
    ({"cylinder": {"length": 0.2}}, "stiffness.cylinder"),
    ({"cylinder": {"stroke": 0.2}}, "stiffness.cylinder"),
    ({"springs": 1}, "stiffness"),
    ([1, 2], "stiffness"),
]


@pytest.mark.parametrize("block,key", BAD_STIFFNESS, ids=[k + str(i) for i, (_, k) in enumerate(BAD_STIFFNESS)])
def test_bad_stiffness_block_raises_config_error_naming_the_key(block, key, tmp_path):
    cfg = copy.deepcopy(_raw("iwr"))
    cfg["stiffness"] = block
    with pytest.raises(ConfigError) as err:
        validate_config(cfg, "bad.yaml")
    msg = str(err.value)
    assert "\n" not in msg and key in msg and "bad.yaml" in msg, msg
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        load_robot(path)
