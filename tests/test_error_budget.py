"""Publication 4's error budget (iwr_calib.thesis.error_budget) against independent computations.

* the carriage-only error is the error of the hexapod base H carried to the tool (the hexapod is
  nominal, so the legs put the platform where the nominal model expects it in H): closed form
  from the carriage kinematics alone, no forward kinematics;
* the first-order budget converges to the exact one as the errors shrink (second order: errors 10x
  smaller -> the difference 100x smaller, relative 10x smaller);
* Publication 4's claims: the carriage dominates the position error; the position error stays under
  10 mm at the error limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from iwr_calib.thesis import error_budget as EB


@pytest.fixture(scope="module")
def budget():
    return EB.error_budget(robots=6, poses=40, seed=1, figure=True)


def test_publication4_geometry():
    r = EB.publication4_robot()
    dh = r.config["carriage"]["dh"]
    assert (dh[0]["a"], dh[2]["d"], dh[2]["a"], dh[3]["a"]) == (0.091, 0.331, 0.252, 0.354)
    # |a_i| = 328 mm, |b_i| = 130 mm (Publication 4, Sec. 4), to the rounding of the thesis' coordinates
    np.testing.assert_allclose(np.linalg.norm(r.geometry.A[:, :2], axis=1), 0.328, atol=0.5e-3)
    np.testing.assert_allclose(np.linalg.norm(r.geometry.B[:, :2], axis=1), 0.130, atol=0.5e-3)


def test_carriage_share_is_the_error_of_H_carried_to_the_tool():
    """Independent closed form for the carriage-only row: |H_true X p - H_nom X p| with X the commanded
    platform pose in H (the same random draws as error_budget, reproduced here by the same seed)."""
    import dataclasses

    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.measure.wires import euler_zyx_to_matrix
    from iwr_calib.model import kinematics as K

    robots, poses, seed = 3, 15, 4
    res, _ = EB.error_budget(robots=robots, poses=poses, seed=seed, figure=False)
    robot = EB.publication4_robot()
    g0, lim, rng_ = robot.geometry, EB.PUBLICATION4["limits"], EB.PUBLICATION4["ranges"]
    rng = np.random.default_rng(seed)
    z = res["settings"]["platform_height_m"]
    q = np.column_stack([rng.uniform(rng_[f"q{k}"][0], rng_[f"q{k}"][1], size=poses) for k in range(1, 5)])
    X = np.tile(np.eye(4), (poses, 1, 1))
    X[:, :3, :3] = euler_zyx_to_matrix(np.column_stack([rng.uniform(a, b, poses) for a, b in rng_["euler_zyx"]]))
    X[:, 2, 3] = z
    sign_dh = rng.choice([-1.0, 1.0], (robots, 4, 4))
    dh_lim = np.tile([lim["angle"], lim["length"], lim["length"], lim["angle"]], (4, 1))
    em = EM.make_error_model("dh54", g0, robot.config)
    errs = []
    for k in range(robots):
        g = dataclasses.replace(em, dh=np.asarray(em.dh) + sign_dh[k] * dh_lim).geometry(np.zeros(54))
        errs.append(np.linalg.norm((K.carriage_poses(g, q) @ X)[:, :3, 3] - (K.carriage_poses(g0, q) @ X)[:, :3, 3],
                                   axis=1))
    errs = np.array(errs)
    s = res["position"]["exact"]["carriage"]
    assert s["mean"] == pytest.approx(errs.mean(), rel=1e-9) and s["max"] == pytest.approx(errs.max(), rel=1e-9)


def test_first_order_is_the_limit_of_the_exact_budget():
    gaps = []
    for scale in (1.0, 0.1):
        res, _ = EB.error_budget(robots=4, poses=20, seed=2, figure=False, scale=scale)
        gaps.append(res["position"]["first_order_vs_exact_max"] / res["position"]["exact"]["robot"]["max"])
    assert gaps[0] < 0.02                              # the paper's linearisation is adequate at its limits
    assert gaps[0] / gaps[1] == pytest.approx(10, rel=0.3)      # relative gap linear in the error size


def test_publication4_claims(budget, tmp_path):
    res, fig = budget
    pos = res["position"]["exact"]
    assert pos["robot"]["max"] < 10e-3                                   # "not greater than 10 mm"
    assert res["position"]["exact"]["carriage_share_of_mean"] > 0.7      # the carriage dominates (paper: ~80 %)
    assert pos["carriage"]["mean"] > 2 * pos["hexapod"]["mean"]
    assert res["settings"]["legs_in_stroke"] == 1.0                      # the sampled poses are reachable
    fig.savefig(tmp_path / "b.png")
    assert (tmp_path / "b.png").read_bytes()[:4] == b"\x89PNG"
