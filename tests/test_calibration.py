"""Calibration core: exact recovery, identifiability, noise-limited accuracy, registration."""

from __future__ import annotations

import numpy as np

from iwr_calib.calibrate.errormodels import drop_preference
import pytest

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate import identify as I
from iwr_calib.model import kinematics as K
from iwr_calib.calibrate import presets
from iwr_calib.model import se3
from iwr_calib.iwr import simulation as S
from iwr_calib.calibrate import validate as V
from iwr_calib.calibrate.identifiability import analyse
from iwr_calib.calibrate.identify import DEOptions
from iwr_calib.calibrate.objectives import Dataset, Noise, Objective
from iwr_calib.model.robot import load_robot


@pytest.fixture(scope="module")
def iwr():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def dh():
    return load_robot("thesis_dh")


def _projected_error(obj: Objective, em, theta_hat, theta_true):
    """Relative error of the identifiable combinations (row space of the column-scaled J)."""
    J = obj.jacobian(em, theta_true)
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0] = 1
    Js = J / norms
    _, s, Vt = np.linalg.svd(Js, full_matrices=False)
    r = int(np.sum(s > 1e-8 * s[0]))
    P = Vt[:r].T @ Vt[:r]
    a, b = P @ (norms * theta_hat), P @ (norms * theta_true)
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def _heldout_error(cal, ex):
    e = V.pose_errors(cal.geometry, ex.validation, reference=ex.validation_truth)
    return float(np.max(e["position"])), float(np.max(e["rotation"]))


@pytest.mark.parametrize("config,model,errors,rank", [
    ("iwr", "full", "random", 54),
    ("iwr", "poe60", "thesis", 54),
    ("thesis_dh", "dh54", "thesis", 50),
    ("thesis_dh", "dh36", "thesis", 36),
])
def test_noise_free_recovery(config, model, errors, rank, iwr, dh):
    robot = iwr if config == "iwr" else dh
    ex = S.simulate(robot, model=model, errors=errors, n_identification=40, n_validation=20, noise=None, seed=11)
    cal = I.calibrate(robot, ex.identification, model=model, reject_outliers=False)
    assert cal.identifiability.rank == rank
    pos, rot = _heldout_error(cal, ex)
    assert pos < 1e-9 and rot < 1e-9
    # identifiable combinations in physical form (the parameters themselves are not unique):
    # universal joints A_i in M for any carriage readings, spherical joints B_i, leg offsets
    if True:
        g_true, g_hat = ex.true_geometry, cal.geometry
        q = ex.validation.q
        a_true = se3.transform_points(K.carriage_poses(g_true, q), g_true.A)
        a_hat = se3.transform_points(K.carriage_poses(g_hat, q), g_hat.A)
        assert np.max(np.abs(a_hat - a_true)) < 1e-9 * np.max(np.abs(a_true))
        assert np.max(np.abs(g_hat.B - g_true.B)) < 1e-9 * np.max(np.abs(g_true.B))
        assert np.allclose(g_hat.leg_offsets, g_true.leg_offsets, rtol=1e-9, atol=1e-13)


def test_dh36_reproduces_table4_exactly(dh):
    """Table 4: the 36-parameter model recovers every preset error (noise-free)."""
    ex = S.simulate(dh, model="dh36", errors="thesis", n_identification=30, n_validation=5, noise=None, seed=2)
    cal = I.calibrate(dh, ex.identification, model="dh36", reject_outliers=False)
    em = I.error_model_of(cal)
    truth = presets.thesis_errors(em)
    assert np.max(np.abs(cal.theta - truth) / np.maximum(np.abs(truth), 1e-6)) < 1e-8
    # standard deviations are tiny without noise (thesis: 1e-6 mm, 1e-9 rad)
    assert np.all(cal.std < 1e-9)


def test_dh54_dependencies_match_thesis(dh):
    """Table 3 / Figs. 12-17: delta a4 ~ x of all A_i, delta d4 ~ y of all A_i, theta4/alpha4 ~ z."""
    ex = S.simulate(dh, model="dh54", errors="thesis", n_identification=40, n_validation=5, noise=None, seed=3)
    cal = I.calibrate(dh, ex.identification, model="dh54", reject_outliers=False)
    ident = cal.identifiability
    dropped = {ident.parameters[i].name for i in ident.dropped}
    assert dropped == {"link4.dh.theta", "link4.dh.alpha", "link4.dh.d", "link4.dh.a"}
    names = [p.name for p in ident.parameters]
    N = ident.null_space
    col_a4 = N[:, [ident.parameters[i].name for i in ident.dropped].index("link4.dh.a")]
    # a change of a4 is matched by equal x shifts of all six A_i (A in frame {4}, x along x4)
    assert np.allclose([col_a4[names.index(f"A{i}.point.x")] for i in range(1, 7)], -1.0, atol=1e-9)
    col_d4 = N[:, [ident.parameters[i].name for i in ident.dropped].index("link4.dh.d")]
    assert np.allclose(np.abs([col_d4[names.index(f"A{i}.point.y")] for i in range(1, 7)]), 1.0, atol=1e-9)
    # the identifiable parts of Table 3: every B, leg offset and DH error of links 1-3 exactly
    em = I.error_model_of(cal)
    truth = presets.thesis_errors(em)
    exact = [j for j, p in enumerate(ident.parameters)
             if (p.kind == "point" and p.element[0] == "B") or p.kind == "offset" or p.element in ("link1", "link2", "link3")]
    assert np.max(np.abs(cal.theta[exact] - truth[exact])) < 1e-12


def test_poe60_reproduces_tables_7_8(iwr):
    """Tables 7/8 noise-free: hexapod errors exactly, joint lines exactly (normalised twists)."""
    robot = iwr
    em = EM.make_error_model("poe60", robot.geometry, robot.config)
    truth = presets.thesis_errors(em)
    ex = S.simulate(robot, model="poe60", errors="thesis", n_identification=40, n_validation=10, noise=None, seed=4)
    cal = I.calibrate(robot, ex.identification, model="poe60", register=False, reject_outliers=False)
    hexa = [j for j, p in enumerate(em.parameters) if p.kind in ("point", "offset")]
    assert np.max(np.abs(cal.theta[hexa] - truth[hexa])) < 1e-11
    # the carriage joint lines/directions are those of the assumed twists
    g_hat, g_true = cal.geometry, ex.true_geometry
    q = ex.validation.q
    assert np.max(np.abs(K.carriage_poses(g_hat, q) - K.carriage_poses(g_true, q))) < 1e-11
    # the six normalisation directions are reported as unidentifiable
    assert cal.identifiability.rank == 54 and len(cal.identifiability.dropped) == 6


def test_identifiable_set_independent_of_pose_count(iwr):
    results = {}
    for n in (25, 100, 1000):
        ex = S.simulate(iwr, model="full", errors="random", n_identification=n, n_validation=20, noise=None, seed=5)
        em = EM.make_error_model("full", iwr.geometry)
        ident = analyse(Objective(ex.identification, "inverse").jacobian(em, em.zero()), em.parameters, order=drop_preference)
        cal = I.calibrate(iwr, ex.identification, model="full", reject_outliers=False)
        results[n] = (ident.rank, tuple(ident.identifiable), _heldout_error(cal, ex)[0])
    ranks = {v[0] for v in results.values()}
    sets = {v[1] for v in results.values()}
    assert ranks == {54}
    assert len(sets) == 1
    assert all(v[2] < 1e-9 for v in results.values())


def test_full_model_unidentifiable_directions_in_words(iwr):
    ex = S.simulate(iwr, model="full", errors="random", n_identification=30, n_validation=2, noise=None, seed=6)
    cal = I.calibrate(iwr, ex.identification, model="full", reject_outliers=False)
    text = "\n".join(cal.identifiability.descriptions())
    # the carriage tip is one combination with all the A_i (rigid motion of the universal joints)
    assert "tip.placement.tx is not separable from" in text
    assert all(f"A{i}.point.x" in text for i in range(1, 7))
    # prismatic joint offsets are translations of the base
    assert "q1.offset" in text and "q2.offset" in text
    assert len(cal.identifiability.dropped) == 82 - 54


def _linearised_limit(robot, ex, cal, noise: Noise) -> float:
    """Expected held-out position rms of the linearised estimator (analytic, no Monte Carlo)."""
    em = I.error_model_of(cal)
    idx = cal.identifiability.identifiable
    d = ex.identification
    obj = Objective(d, "inverse", noise)
    theta = cal.theta
    J = obj.jacobian(em, theta)[:, idx]
    g = em.geometry(theta)
    # sensitivity of the weighted leg residuals to the pose noise (position in M, rotation about T axes)
    T_M_H = K.carriage_poses(g, d.q)
    b = se3.transform_points(d.T_M_T, g.B)
    a = se3.transform_points(T_M_H, g.A)
    u = (b - a) / np.linalg.norm(b - a, axis=-1, keepdims=True)
    wt = np.einsum("nji,nkj->nki", d.T_M_T[:, :3, :3], u)
    n = d.n
    E = np.zeros((n * 6, n * 6))
    for j in range(n):
        rows = slice(6 * j, 6 * j + 6)
        E[rows, 6 * j:6 * j + 3] = -u[j] * noise.position / noise.leg
        E[rows, 6 * j + 3:6 * j + 6] = -np.cross(g.B, wt[j]) * noise.rotation / noise.leg
    A = np.linalg.solve(J.T @ J, J.T @ E)
    cov = A @ A.T
    vt = Dataset(q=ex.validation.q, legs=ex.validation.legs, T_M_T=ex.validation_truth)
    Jf = Objective(vt, "forward", Noise(1.0, 1.0, 1.0)).jacobian(em, theta)[:, idx].reshape(vt.n, 6, -1)[:, :3]
    Jf = Jf.reshape(vt.n * 3, -1)
    return float(np.sqrt(np.trace(Jf @ cov @ Jf.T) / vt.n))


def test_laser_tracker_noise_limited_accuracy(iwr):
    """50 random poses, random errors, laser-tracker noise: within 1.2x of the noise limit."""
    noise = Noise()
    achieved, limits, befores = [], [], []
    for seed in range(4):
        ex = S.simulate(iwr, model="full", errors="random", n_identification=50, n_validation=25, noise=noise,
                        seed=100 + seed)
        cal = I.calibrate(iwr, ex.identification, model="full")
        e = V.pose_errors(cal.geometry, ex.validation, reference=ex.validation_truth)
        achieved.append(np.mean(e["position"] ** 2))
        limits.append(_linearised_limit(iwr, ex, cal, noise) ** 2)
        befores.append(V.before_after(iwr.geometry, None, ex.validation, reference=ex.validation_truth)["before"]["pos_rms_m"])
    rms, limit = np.sqrt(np.mean(achieved)), np.sqrt(np.mean(limits))
    assert rms < 1.2 * limit, (rms, limit)
    assert rms > 0.6 * limit, (rms, limit)   # the limit is a real estimate, not a loose bound
    assert rms < 0.02 * np.mean(befores)     # far below "before" (Table 9: 0.36 mm -> 0.001 mm)


def test_far_measurement_frame_and_base_offset(iwr):
    """A measurement frame ~1 m away and rotated 30 deg, plus a 1 mm base offset: register, then refine."""
    em = EM.make_error_model("full", iwr.geometry)
    theta = np.zeros(em.n)
    theta[:6] = [0.4, -0.7, 0.55, 0.1, -0.3, np.pi / 6]   # base twist: hundreds of mm, 30 deg
    theta[6] = 1e-3                                        # q1 placement x: 1 mm
    ex = S.simulate(iwr, model="full", theta_true=theta, n_identification=30, n_validation=10, noise=None, seed=8)
    cal = I.calibrate(iwr, ex.identification, model="full", reject_outliers=False)
    pos, rot = _heldout_error(cal, ex)
    assert pos < 1e-9 and rot < 1e-9
    # without registration the same start is far from the optimum and is caught by the registration step
    assert np.linalg.norm(cal.geometry.base[:3, 3] - ex.true_geometry.base[:3, 3]) < 2e-3


def test_forward_objective_position_only(iwr):
    """Position-only data (one reflector) calibrates through the forward objective."""
    ex = S.simulate(iwr, model="full", errors="random", n_identification=40, n_validation=10, noise=None, seed=9)
    d = ex.identification
    pos_only = Dataset(q=d.q, legs=d.legs, position=d.T_M_T[:, :3, 3])
    cal = I.calibrate(iwr, pos_only, model="full", reject_outliers=False)
    assert cal.objective == "forward"
    pos, _ = _heldout_error(cal, ex)
    assert pos < 1e-9
    # fewer directions are observable from positions alone than from full poses
    assert cal.identifiability.rank < 54


def test_de_population_matches_single_evaluations(iwr):
    ex = S.simulate(iwr, model="poe60", errors="thesis", n_identification=10, n_validation=2, noise=None, seed=10)
    em = EM.make_error_model("poe60", iwr.geometry)
    obj = Objective(ex.identification, "inverse")
    pop = np.random.default_rng(0).normal(0, 1e-4, (7, em.n))
    batched = obj.residuals(em.geometry(pop))
    single = np.array([obj.residuals(em.geometry(p)) for p in pop])
    assert np.allclose(batched, single, rtol=1e-12, atol=1e-9)


def test_de_then_lm_reaches_the_optimum(dh):
    ex = S.simulate(dh, model="dh36", errors="thesis", n_identification=15, n_validation=5, noise=None, seed=12)
    opts = DEOptions(maxiter=40, population=60, bound=1.0, seed=1)
    history = []
    cal = I.calibrate(dh, ex.identification, model="dh36", method="de+lm", de=opts, reject_outliers=False,
                      progress=lambda g, n, f: history.append(f))
    assert len(history) > 0 and history[-1] <= history[0]
    pos, _ = _heldout_error(cal, ex)
    assert pos < 1e-9
    assert cal.history and cal.history[-1]["generation"] == len(history)


def test_too_few_poses_is_a_clear_error(iwr):
    from iwr_calib.errors import DataError

    ex = S.simulate(iwr, model="full", errors="random", n_identification=5, n_validation=1, noise=None, seed=13)
    with pytest.raises(DataError, match="need at least"):
        I.calibrate(iwr, ex.identification, model="full")


def test_compensation_puts_the_true_robot_on_target(iwr):
    """Leg commands from the calibrated model drive the TRUE robot to the targets (noise level)."""
    from iwr_calib.iwr.compensation import leg_commands

    ex = S.simulate(iwr, model="poe60", errors="thesis", n_identification=50, n_validation=20, noise=Noise(), seed=21)
    cal = I.calibrate(iwr, ex.identification, model="poe60")
    targets = ex.validation_truth
    q = ex.validation.q
    for geom, limit in ((iwr.geometry, None), (cal.geometry, 2e-5)):
        cmd = leg_commands(geom, q, targets, iwr.ranges["l1"])
        reached = K.tool_poses(ex.true_geometry, q, cmd.legs, targets).T_M_T
        err = np.linalg.norm(reached[:, :3, 3] - targets[:, :3, 3], axis=1)
        if limit is None:
            nominal_err = err.max()
        else:
            assert err.max() < limit < nominal_err / 100
        assert np.all(cmd.residual < 1e-9)


def test_de_population_over_a_process_pool_gives_the_same_result(dh):
    """The map-like ``workers`` (here a local pool of 2 processes) changes where, not what."""
    ex = S.simulate(dh, model="dh36", errors="thesis", n_identification=15, n_validation=2, noise=None, seed=12)
    results = []
    for workers in (1, 2):
        opts = DEOptions(maxiter=15, population=40, bound=1.0, seed=3, workers=workers)
        cal = I.calibrate(dh, ex.identification, model="dh36", method="de", de=opts, reject_outliers=False)
        results.append(cal.theta)
    assert np.array_equal(results[0], results[1])
