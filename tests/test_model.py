"""The kinematic model checked against independent computations.

Every test compares two computations that share no code path beyond the geometry numbers: the
expanded URDF in Pinocchio and in yourdfpy; the DH carriage against the thesis' closed form
(eq. 7) and a plain product of eq. (6) over Table 1; the 25-DOF loop closure (closure.py,
Pinocchio constraints) against the batched 6-equation Newton of kinematics.py, also on perturbed
geometries written into the model; inverse -> forward kinematics round trips; analytic
Jacobians against central differences; the se3 helpers against Pinocchio; config validation.
SI units throughout.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

from iwr_calib.model import closure as C
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model import workspace as W
from iwr_calib.model.config import ACTUATED_JOINTS, read_config, validate_config
from iwr_calib.errors import ConfigError
from iwr_calib.model.geometry import Geometry
from iwr_calib.model.robot import expand_urdf, load_robot, load_robot_from_dict

CONFIGS = ("iwr", "thesis_dh")


def assert_close(actual, desired, atol, err_msg=""):
    """Absolute comparison only (numpy's default rtol=1e-7 would hide errors on large values)."""
    np.testing.assert_allclose(actual, desired, rtol=0, atol=atol, err_msg=err_msg)


@pytest.fixture(scope="module", params=CONFIGS)
def robot(request):
    return load_robot(request.param)


@pytest.fixture(scope="module")
def robots():
    return {name: load_robot(name) for name in CONFIGS}


def _jid(robot, name):
    return robot.model.getJointId(name)


def _rot_angle(Ra, Rb):
    """Rotation angle between rotation matrices (..., 3, 3), without the package's log3."""
    Rrel = np.einsum("...ji,...jk->...ik", Ra, Rb)
    vee = np.stack([Rrel[..., 2, 1] - Rrel[..., 1, 2], Rrel[..., 0, 2] - Rrel[..., 2, 0],
                    Rrel[..., 1, 0] - Rrel[..., 0, 1]], -1)
    return np.arctan2(0.5 * np.linalg.norm(vee, axis=-1), 0.5 * (np.trace(Rrel, axis1=-2, axis2=-1) - 1))


# ------------------------------------------------------------------------------ URDF structure
@pytest.mark.parametrize("name", CONFIGS)
def test_urdf_loads_in_pinocchio_and_yourdfpy(name, tmp_path):
    import yourdfpy

    urdf = expand_urdf(name)
    model = pin.buildModelFromXML(urdf)
    assert model.nq == model.nv == 25 and model.njoints - 1 == 25

    path = tmp_path / f"{name}.urdf"
    path.write_text(urdf)
    ud = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert ud.robot.name == "iwr"
    assert len(ud.actuated_joint_names) == 25
    assert set(ud.actuated_joint_names) == {model.names[j] for j in range(1, model.njoints)}

    # Same tree kinematics in both parsers at a random (unclosed) configuration.
    rng = np.random.default_rng(11)
    q = rng.uniform(-0.5, 0.5, model.nq)
    ud.update_cfg({n: q[model.idx_qs[model.getJointId(n)]] for n in ud.actuated_joint_names})
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    frames = ["S", "hexapod_base", "tool", "platform"] + [f"leg{i}_end" for i in range(1, 7)] + \
             [f"platform_b{i}" for i in range(1, 7)]
    for f in frames:
        assert_close(ud.get_transform(f, "world"), data.oMf[model.getFrameId(f)].homogeneous,
                                   atol=1e-12, err_msg=f)


def test_actuated_joints_and_dof(robot):
    model = robot.model
    assert robot.actuated == ACTUATED_JOINTS == ("q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6")
    idx = robot.actuated_idx_q
    assert len(idx) == 10 and np.all(np.diff(idx) > 0), "actuated joints not in the order q1..q4, l1..l6"
    kinds = [model.joints[_jid(robot, n)].shortname().replace("JointModel", "")[0] for n in ACTUATED_JOINTS]
    assert kinds == ["P", "P", "R", "R"] + ["P"] * 6
    assert model.nq == model.nv == 25
    assert sorted(np.concatenate([idx, robot.passive_idx_q]).tolist()) == list(range(25))
    assert len(robot.constraints) == 5


def test_home_configuration_closes_the_loops(robot):
    q = robot.configuration(robot.home_readings())
    data = robot.model.createData()
    cdatas = [c.createData() for c in robot.constraints]
    r = C.constraint_residuals(robot, data, cdatas, q, jacobian=False)
    assert r.shape == (15,)
    assert np.max(np.abs(r)) < 1e-12
    # independently: with Pinocchio frames, leg{i}_end meets platform_b{i} for all six legs
    pin.framesForwardKinematics(robot.model, data, q)
    fid = robot.model.getFrameId
    for i in range(1, 7):
        gap = data.oMf[fid(f"leg{i}_end")].translation - data.oMf[fid(f"platform_b{i}")].translation
        assert np.linalg.norm(gap) < 1e-12, f"leg {i}"
    # and the tool is at the configured home pose in H
    T_H_T = np.linalg.solve(data.oMf[robot.hexapod_base_frame].homogeneous, data.oMf[robot.tool_frame].homogeneous)
    assert_close(T_H_T, robot.geometry.home, atol=1e-12)


# ------------------------------------------------------------------------------ DH carriage
def _dh(theta, d, a, alpha):
    """Thesis eq. (6), one link."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -ca * st, sa * st, a * ct], [st, ca * ct, -sa * ct, a * st], [0, sa, ca, d], [0, 0, 0, 1.0]])


def _eq7(d1, d2, t3, t4, a1=0.0, d3=0.422, a3=0.252, a4=0.354):
    """Thesis eq. (7), the carriage forward kinematics 0T4 as printed."""
    s3, c3, s4, c4 = math.sin(t3), math.cos(t3), math.sin(t4), math.cos(t4)
    return np.array([[s4, 0.0, c4, a1 + d3 + a4 * s4],
                     [-s3 * c4, -c3, s3 * s4, -d2 - a3 * s3 - a4 * s3 * c4],
                     [c3 * c4, -s3, -c3 * s4, d1 + a3 * c3 + a4 * c3 * c4],
                     [0, 0, 0, 1.0]])


def test_thesis_dh_carriage_is_eq7(robots):
    robot = robots["thesis_dh"]
    rng = np.random.default_rng(7)
    q = np.column_stack([rng.uniform(-1, 1, (200, 2)), rng.uniform(-np.pi, np.pi, (200, 2))])
    q[:4] = [[0, 0, 0, 0], [0, 0, np.pi / 2, np.pi / 2], [0.3, -0.2, np.pi, -np.pi / 2], [0, 0, -np.pi / 2, np.pi]]
    expected = np.array([_eq7(*row) for row in q])
    # eq. (7) is the product of eq. (6) over Table 1 (the thesis prints "0A4 1A2 2A3 3A4"; 0A1 is meant)
    table1 = np.array([_dh(0.0, d1, 0.0, np.pi / 2) @ _dh(np.pi / 2, d2, 0.0, np.pi / 2)
                       @ _dh(t3, 0.422, 0.252, np.pi / 2) @ _dh(t4, 0.0, 0.354, -np.pi / 2) for d1, d2, t3, t4 in q])
    assert_close(table1, expected, atol=1e-12)

    batched = K.carriage_poses(robot.geometry, q)
    assert_close(batched, expected, atol=1e-12)

    model, data = robot.model, robot.model.createData()
    legs = robot.home_readings()[4:]
    fid = robot.hexapod_base_frame
    for row, E in zip(q[:50], expected[:50]):
        pin.framesForwardKinematics(model, data, robot.configuration(np.concatenate([row, legs])))
        assert_close(data.oMf[fid].homogeneous, E, atol=1e-12)


# ------------------------------------------------------------------------------ perturbed geometry
def _perturbed(g: Geometry, rng) -> Geometry:
    def twist(sv, sw):
        return pin.exp6(pin.Motion(np.concatenate([rng.normal(0, sv, 3), rng.normal(0, sw, 3)]))).homogeneous

    return g.copy(base=g.base @ twist(0.01, 0.01),
                  placements=np.array([P @ twist(0.002, 0.005) for P in g.placements]),
                  tip=g.tip @ twist(0.002, 0.005),
                  A=g.A + rng.normal(0, 1e-3, (6, 3)), B=g.B + rng.normal(0, 1e-3, (6, 3)),
                  joint_offsets=g.joint_offsets + rng.normal(0, [1e-3, 1e-3, 5e-3, 5e-3]),
                  leg_offsets=g.leg_offsets + rng.normal(0, 1e-3, 6))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_pinocchio_closure_matches_batched_kinematics_on_perturbed_geometry(robot, seed):
    rng = np.random.default_rng(seed)
    g = _perturbed(robot.geometry, rng)
    rg = robot.with_geometry(g)

    # the model really carries the new geometry (read back independently of apply_to)
    back = Geometry.from_model(rg.model, g.home)
    for f in ("base", "placements", "tip", "A", "B", "joint_offsets", "leg_offsets"):
        assert_close(getattr(back, f), getattr(g, f), atol=1e-14, err_msg=f)

    cf = W.sample_configurations(g, robot.ranges, 8, seed)
    fk = K.tool_poses(g, cf.q, cf.legs)
    nominal = K.tool_poses(robot.geometry, cf.q, cf.legs)
    assert np.max(np.abs(nominal.T_M_T[:, :3, 3] - fk.T_M_T[:, :3, 3])) > 1e-3  # the perturbation matters
    assert_close(fk.T_M_T, cf.T_M_T, atol=1e-11)

    model = rg.model
    data = model.createData()
    fid = model.getFrameId
    for k in range(cf.n):
        cl = C.close_loops(rg, cf.readings()[k])
        assert np.max(np.abs(cl.q[rg.passive_idx_q])) > 1e-3  # the loops were not closed at q = 0
        assert_close(cl.T_M_T[:3, 3], fk.T_M_T[k, :3, 3], atol=1e-9)
        assert_close(cl.T_M_T[:3, :3], fk.T_M_T[k, :3, :3], atol=1e-9)
        # leg lengths: Pinocchio distances A_i (leg{i}_u1 joint origin) -> B_i (platform_b{i})
        pin.framesForwardKinematics(model, data, cl.q)
        dist = np.array([np.linalg.norm(data.oMf[fid(f"platform_b{i}")].translation
                                        - data.oMi[model.getJointId(f"leg{i}_u1")].translation)
                         for i in range(1, 7)])
        ik = K.leg_lengths(g, cf.q[k:k + 1], cl.T_M_T[None])[0]
        assert_close(ik + g.leg_offsets, dist, atol=1e-12)
        assert_close(ik, cf.legs[k], atol=1e-9)


# ------------------------------------------------------------------------------ IK -> FK round trips
def test_ik_fk_round_trip(robot):
    cf = W.sample_configurations(robot.geometry, robot.ranges, 600, seed=5)
    lo, hi = robot.ranges["l1"]
    assert np.all((cf.legs >= lo) & (cf.legs <= hi))
    # the sample spans the workspace, so the solver really travels from the home start
    start = K.carriage_poses(robot.geometry, cf.q) @ robot.geometry.home
    assert np.max(np.linalg.norm(cf.T_M_T[:, :3, 3] - start[:, :3, 3], axis=1)) > 0.1
    fk = K.tool_poses(robot.geometry, cf.q, cf.legs)
    assert np.all(fk.converged)
    pos = np.linalg.norm(fk.T_M_T[:, :3, 3] - cf.T_M_T[:, :3, 3], axis=1)
    rot = _rot_angle(fk.T_M_T[:, :3, :3], cf.T_M_T[:, :3, :3])
    assert pos.max() < 1e-10, pos.max()
    assert rot.max() < 1e-10, rot.max()
    # and FK -> IK returns the readings
    assert_close(K.leg_lengths(robot.geometry, cf.q, fk.T_M_T), cf.legs, atol=1e-12)


def test_fk_in_blocks_is_the_whole_batch_bit_for_bit(robot, monkeypatch):
    """solve_platform solves long batches in blocks of FK_CHUNK poses (predict of 100k rows): the
    same bits as one batch (the algorithm before blocks), also with unreachable, NaN and
    warm-started poses; a block with a singular step falls back to the whole batch."""
    cf = W.sample_configurations(robot.geometry, robot.ranges, 300, seed=12)
    legs = cf.legs.copy()
    legs[7, 0] += 2.0        # unreachable
    legs[100, 2] = np.nan
    T_H = np.linalg.inv(K.carriage_poses(robot.geometry, cf.q)) @ cf.T_M_T
    for X0 in (None, T_H):
        monkeypatch.setattr(K, "FK_CHUNK", 10**9)
        whole = K.solve_platform(robot.geometry, legs, X0)
        monkeypatch.setattr(K, "FK_CHUNK", 64)
        blocks = K.solve_platform(robot.geometry, legs, X0)
        for name in ("T_H_T", "converged", "residual"):
            assert getattr(whole, name).tobytes() == getattr(blocks, name).tobytes(), name
        assert whole.iterations == blocks.iterations
        assert not whole.converged[7] and not whole.converged[100] and whole.converged.sum() == 298
    solve = np.linalg.solve

    def singular_in_blocks(A, b):
        if len(A) <= 64:
            raise np.linalg.LinAlgError("Singular matrix")
        return solve(A, b)
    monkeypatch.setattr(np.linalg, "solve", singular_in_blocks)
    again = K.solve_platform(robot.geometry, legs)
    monkeypatch.setattr(K, "FK_CHUNK", 10**9)
    assert again.T_H_T.tobytes() == K.solve_platform(robot.geometry, legs).T_H_T.tobytes()


def test_loop_closure_fk_matches_newton_fk(robot):
    cf = W.sample_configurations(robot.geometry, robot.ranges, 20, seed=9)
    fk = K.tool_poses(robot.geometry, cf.q, cf.legs)
    for k in range(cf.n):
        cl = C.close_loops(robot, cf.readings()[k])
        assert np.linalg.norm(cl.T_M_T[:3, 3] - fk.T_M_T[k, :3, 3]) < 1e-9
        assert _rot_angle(cl.T_M_T[:3, :3], fk.T_M_T[k, :3, :3]) < 1e-9
        assert np.linalg.norm(cl.T_M_T[:3, 3] - cf.T_M_T[k, :3, 3]) < 1e-9


# ------------------------------------------------------------------------------ Jacobians
def test_platform_jacobian_vs_central_differences(robot):
    g = robot.geometry
    rng = np.random.default_rng(3)
    X = g.home @ se3.exp6(np.column_stack([rng.uniform(-0.04, 0.04, (10, 2)), rng.uniform(0.01, 0.16, 10),
                                           rng.uniform(-0.12, 0.12, (10, 3))]))
    J = K.platform_jacobian(g, X)
    assert J.shape == (10, 6, 6)

    def lengths(T):  # |A_i B_i| in H, written out
        return np.linalg.norm(T[:3, :3] @ g.B.T + T[:3, 3:4] - g.A.T, axis=0)

    h = 1e-6
    for n in range(10):
        Jfd = np.empty((6, 6))
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            Jfd[:, k] = (lengths(X[n] @ pin.exp6(pin.Motion(e)).homogeneous)
                         - lengths(X[n] @ pin.exp6(pin.Motion(-e)).homogeneous)) / (2 * h)
        assert_close(J[n], Jfd, atol=1e-8)


def test_constraint_jacobian_vs_central_differences(robot):
    rng = np.random.default_rng(4)
    data = robot.model.createData()
    cdatas = [c.createData() for c in robot.constraints]
    h = 1e-6
    for _ in range(3):
        q = robot.configuration(robot.home_readings() + rng.uniform(-0.02, 0.02, 10), rng.uniform(-0.3, 0.3, 15))
        r, J = C.constraint_residuals(robot, data, cdatas, q)
        assert np.max(np.abs(r)) > 1e-3  # away from closure: the residual is not trivially zero
        assert J.shape == (15, robot.model.nv)
        Jfd = np.empty_like(J)
        for k in range(robot.model.nv):  # all joints are 1-DOF: q + dq is pin.integrate
            e = np.zeros(robot.model.nv)
            e[k] = h
            Jfd[:, k] = (C.constraint_residuals(robot, data, cdatas, pin.integrate(robot.model, q, e), False)
                         - C.constraint_residuals(robot, data, cdatas, pin.integrate(robot.model, q, -e), False)) / (2 * h)
        assert_close(J, Jfd, atol=1e-8)


# ------------------------------------------------------------------------------ se3 vs Pinocchio
_ANGLES = [0.0, 1e-12, 1e-9, 1e-6, 1e-5, 9.9e-5, 1e-4, 1.01e-4, 3e-4, 1e-3, 0.3, 1.0, 2.0, 3.0,
           np.pi - 1e-2, np.pi - 1e-3, np.pi - 2e-4, np.pi - 1e-4, np.pi - 1e-5, np.pi - 1e-7, np.pi - 1e-9]


def _rotvecs(theta, n=40, seed=0):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(n, 3))
    return theta * axis / np.linalg.norm(axis, axis=1, keepdims=True)


@pytest.mark.parametrize("theta", _ANGLES)
def test_se3_exp_log_vs_pinocchio(theta):
    w = _rotvecs(theta)
    v = np.random.default_rng(1).normal(size=(len(w), 3))
    xi = np.hstack([v, w])
    R = np.array([pin.exp3(x) for x in w])
    T = np.array([pin.exp6(pin.Motion(x)).homogeneous for x in xi])
    assert_close(se3.exp3(w), R, atol=1e-14)
    assert_close(se3.exp6(xi), T, atol=1e-12)
    # Pinocchio's own log3/log6 lose up to ~3e-11 near pi - 1e-2 (its general formula), so the
    # tight check is against the rotation vectors / twists the matrices were made from.
    assert_close(se3.log3(R), np.array([pin.log3(x) for x in R]), atol=1e-10)
    assert_close(se3.log3(R), w, atol=1e-12)
    assert_close(se3.log6(T), np.array([pin.log6(pin.SE3(x)).vector for x in T]), atol=1e-10)
    assert_close(se3.log6(T), xi, atol=1e-12)


def test_se3_log_at_exactly_pi():
    """At theta = pi the axis sign is arbitrary: check exp(log R) = R and |log R| = pi."""
    axes = np.vstack([np.eye(3), _rotvecs(1.0, 20, seed=3)])
    R = np.array([pin.exp3(np.pi * n) for n in axes])
    w = se3.log3(R)
    assert_close(np.linalg.norm(w, axis=1), np.full(len(w), np.pi), atol=1e-12)
    assert_close(np.array([pin.exp3(x) for x in w]), R, atol=1e-12)
    T = np.tile(np.eye(4), (len(R), 1, 1))
    T[:, :3, :3], T[:, :3, 3] = R, [0.1, -0.2, 0.3]
    assert_close(np.array([pin.exp6(pin.Motion(x)).homogeneous for x in se3.log6(T)]), T, atol=1e-12)


@pytest.mark.parametrize("theta", [0.5, np.pi - 1e-5])
def test_se3_unbatched_inputs(theta):
    """'Leading batch dimensions allowed': zero of them (a single (3,3) / (4,4) / (6,)) too."""
    w = _rotvecs(theta, 1, seed=4)[0]
    xi = np.concatenate([[0.1, 0.2, -0.3], w])
    R, T = pin.exp3(w), pin.exp6(pin.Motion(xi)).homogeneous
    assert_close(se3.exp3(w), R, atol=1e-14)
    assert_close(se3.exp6(xi), T, atol=1e-14)
    assert_close(se3.log3(R), w, atol=1e-12)
    assert_close(se3.log6(T), xi, atol=1e-12)
    assert_close(se3.inv(T), np.linalg.inv(T), atol=1e-14)


@pytest.mark.parametrize("theta", [0.0, 1e-9, 1e-5, 0.7, 2.5, np.pi - 1e-3, np.pi - 1e-6])
def test_se3_quaternions_vs_pinocchio(theta):
    w = _rotvecs(theta, seed=2)
    R = np.array([pin.exp3(x) for x in w])
    quat_pin = np.array([pin.Quaternion(x).coeffs() for x in R])  # [x, y, z, w]
    quat_pin *= np.where(quat_pin[:, 3:] < 0, -1.0, 1.0)
    assert_close(se3.matrix_to_quat(R), quat_pin, atol=1e-12)
    rng = np.random.default_rng(5)
    q = rng.normal(size=(40, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    assert_close(se3.quat_to_matrix(q),
                               np.array([pin.Quaternion(x).toRotationMatrix() for x in q]), atol=1e-14)


def test_se3_small_helpers_vs_pinocchio():
    rng = np.random.default_rng(6)
    xi = rng.normal(size=(30, 6))
    T = np.array([pin.exp6(pin.Motion(x)).homogeneous for x in xi])
    assert_close(se3.inv(T), np.array([pin.SE3(x).inverse().homogeneous for x in T]), atol=1e-14)
    p = rng.normal(size=(30, 5, 3))
    assert_close(se3.transform_points(T, p),
                               np.array([[pin.SE3(Tn).act(x) for x in pn] for Tn, pn in zip(T, p)]), atol=1e-14)
    assert_close(se3.skew(xi[:, 3:]), np.array([pin.skew(x) for x in xi[:, 3:]]), atol=0)
    axis = np.array([0.0, 0.6, 0.8])
    ang = rng.uniform(-np.pi, np.pi, 30)
    assert_close(se3.axis_rotation(axis, ang), np.array([pin.AngleAxis(a, axis).matrix() for a in ang]),
                               atol=1e-14)
    Ra, Rb = T[:15, :3, :3], T[15:, :3, :3]
    assert_close(se3.rotation_error(Ra, Rb),
                               [np.linalg.norm(pin.log3(a.T @ b)) for a, b in zip(Ra, Rb)], atol=1e-12)


# ------------------------------------------------------------------------------ bad configs
def _raw(name):
    return yaml.safe_load((Path(read_config(name)[1])).read_text())


def _del(path):
    def edit(cfg):
        node = cfg
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return edit


def _set(path, value):
    def edit(cfg):
        node = cfg
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


BAD = [
    ("iwr", _del(["format"]), "format"),
    ("iwr", _set(["version"], 2), "version"),
    ("iwr", _set(["robot"], "abb_irb"), "robot"),
    ("iwr", _del(["hexapod"]), "hexapod"),
    ("iwr", _del(["hexapod", "A"]), "hexapod.A"),
    ("iwr", _del(["hexapod", "home"]), "hexapod.home"),
    ("iwr", _del(["hexapod", "leg_range"]), "hexapod.leg_range"),
    ("iwr", _del(["carriage", "tip"]), "carriage.tip"),
    ("iwr", _del(["carriage", "joints", 1, "range"]), "carriage.joints[1].range"),
    ("iwr", _set(["hexapod", "B", 2, 1], float("nan")), "hexapod.B[2]"),
    ("iwr", _set(["carriage", "joints", 2, "xyz", 0], float("nan")), "carriage.joints[2].xyz"),
    ("iwr", _set(["hexapod", "leg_offsets", 4], float("inf")), "hexapod.leg_offsets"),
    ("thesis_dh", _del(["carriage", "dh", 2, "a"]), "carriage.dh[2].a"),
    ("thesis_dh", _set(["carriage", "dh", 3, "alpha"], float("nan")), "carriage.dh[3].alpha"),
    ("thesis_dh", _set(["carriage", "dh", 0, "name"], "x1"), "carriage.dh[0]"),
]


@pytest.mark.parametrize("base,edit,key", BAD, ids=[f"{b}-{k}" for b, _, k in BAD])
def test_bad_config_raises_config_error_naming_the_key(base, edit, key, tmp_path):
    cfg = copy.deepcopy(_raw(base))
    edit(cfg)
    with pytest.raises(ConfigError) as err:
        validate_config(cfg, "bad.yaml")
    msg = str(err.value)
    assert "\n" not in msg and key in msg and "bad.yaml" in msg, msg
    # through a file (YAML .nan/.inf) and through the loaders as well
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    for load in (load_robot, expand_urdf):
        with pytest.raises(ConfigError) as err:
            load(path)
        assert "\n" not in str(err.value) and key in str(err.value) and str(path) in str(err.value)
    with pytest.raises(ConfigError):
        load_robot_from_dict(cfg)


def test_unknown_config_name_raises_config_error():
    with pytest.raises(ConfigError, match="no_such_robot") as err:
        load_robot("no_such_robot")
    assert "\n" not in str(err.value)


def test_good_configs_validate():
    for name in CONFIGS:
        cfg = _raw(name)
        assert validate_config(cfg, name)["name"] == name
