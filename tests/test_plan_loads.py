"""Planning loads (issue 25 item 5): ``plan --loads LOADS.csv`` chooses (configuration, load) pairs so that the
joint stiffnesses become identifiable, and predicts the held-out loaded-pose error.

Both families (the ``family`` fixture: the IWR and a serial UR5).  Checks against independent
computations: the compliance columns against central differences of the loaded poses of the model
layer (the IWR's :func:`iwr_calib.model.elastostatics.loaded_tool_poses`, the serial robot's yielded
joints through its forward kinematics); without ``--loads`` the plan is the one of the code before
loads (numbers pinned from commit a55fe0d); a zero-only list with ``--stiffness none`` is the plan
without loads; loads make the stiffnesses identifiable and the zero load alone does not; simulated
robots with secret stiffnesses, measured on the planned (configuration, load) pairs and calibrated
under load, reach the predicted held-out loaded-pose error; bad loads files are one-line errors.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from iwr_calib.cli.app import main
from iwr_calib.family.registry import resolve
from iwr_calib.measure.csv_columns import WRENCH
from iwr_calib.measure.dataset import LASER_TRACKER
from iwr_calib.measure.targets import Target
from iwr_calib.model import se3
from iwr_calib.plan.campaign import PlanOptions, plan_poses
from iwr_calib.plan.loads import ComplianceColumns, axis_loads, load_rows, with_wrench, wrench_of


@dataclass
class Case:
    """A robot of one family and what the load tests need of it."""

    name: str
    robot_args: list
    fam: object
    rob: object
    loads: np.ndarray                    # the list: no load, then six axis loads (N, N m)
    n_s: int                             # compliances
    first_word: str                      # the first compliance in words
    other_choice: str                    # a --stiffness choice other than all, and how many it frees
    other_free: int
    loaded_pose: Callable                # (readings, W, s) -> nominal loaded tool poses (n, 4, 4) in M


@pytest.fixture(scope="module", params=["iwr", "serial"])
def family(request) -> Case:
    if request.param == "iwr":
        from iwr_calib.model.elastostatics import loaded_tool_poses

        fam = resolve("iwr")
        rob = fam.load_robot("iwr")

        def iwr_pose(r, W, s):
            return loaded_tool_poses(rob.geometry, r[:, :4], r[:, 4:], W, s, rob.stiffness).T_M_T

        return Case("iwr", [], fam, rob, axis_loads(3000.0, 300.0), 10, "lambda_1", "carriage", 4, iwr_pose)
    from iwr_calib.serial.loads import loaded_joint_readings

    fam = resolve("ur5")
    rob = fam.load_robot("ur5")
    m0 = rob.perturbed_model(rob.zero())

    def serial_pose(r, W, s):
        return rob.tool_poses(loaded_joint_readings(rob, m0, r, W, s), model=m0)

    return Case("serial", ["--robot", "ur5"], fam, rob, axis_loads(200.0, 20.0), 6, "k_shoulder_pan_joint", "none", 0,
                serial_pose)


def _targets(scale: float) -> tuple:
    P1, P2 = np.eye(4), se3.exp6(np.array([-0.05, 0.09, 0.05, 0.3, -0.2, 0.1]) * np.r_[scale, scale, scale, 1, 1, 1])
    P1[:3, 3] = np.array([0.1, 0.0, 0.05]) * scale
    return (Target("target1", 1, "point", P1), Target("target2", 2, "frame", P2))


# ----------------------------------------------------------------------------- (a) the columns
@pytest.mark.parametrize("with_targets", [False, True])
def test_compliance_columns_are_central_differences_of_the_loaded_poses(family, with_targets):
    """d(weighted residual)/ds at s = 0 against central differences (h = 1e-5) of the model layer's
    loaded poses (tool frame, or a point and a frame target on it): position rows (p - p0) / sigma_p in
    M, rotation rows log(R0^T R) / sigma_r; an unloaded pose has zero columns."""
    fam, rob = family.fam, family.rob
    targets = _targets(1.0 if family.name == "iwr" else 0.5) if with_targets else None
    opts = PlanOptions(loaded=True, targets=targets)
    pm = fam.plan_model(rob, opts)
    cols = ComplianceColumns(pm, fam.plan_compliance(rob, "all"))
    rng = np.random.default_rng(4)
    c = fam.plan_candidates(rob, 5, rng, None, opts)
    W = rng.uniform(-1, 1, (5, 6)) * family.loads[1:].max(axis=0)
    W[2] = 0.0
    c = with_wrench(c, W)
    B, P = cols.blocks(c), cols.position_blocks(c)
    places = [t.placement for t in targets] if targets else [np.eye(4)]
    kinds = [t.kind for t in targets] if targets else ["frame"]
    assert B.shape == (5, sum(3 if k == "point" else 6 for k in kinds), family.n_s)
    assert P.shape == (5, 3 * len(places), family.n_s)
    sp, sr = LASER_TRACKER.position, LASER_TRACKER.rotation
    T0 = family.loaded_pose(c.readings, W, np.zeros(family.n_s))

    def residuals(T, points_only=False):
        out = []
        for Pk, kind in zip(places, kinds):
            Tk, T0k = T @ Pk, T0 @ Pk
            out.append((Tk[:, :3, 3] - T0k[:, :3, 3]) / sp)
            if kind == "frame" and not points_only:
                out.append(se3.log3(np.swapaxes(T0k[:, :3, :3], 1, 2) @ Tk[:, :3, :3]) / sr)
        return np.concatenate(out, axis=1)

    h = 1e-5
    fd, fd_p = np.zeros_like(B), np.zeros_like(P)
    for j in range(family.n_s):
        e = np.zeros(family.n_s)
        e[j] = h
        Tp, Tm = family.loaded_pose(c.readings, W, e), family.loaded_pose(c.readings, W, -e)
        fd[:, :, j] = (residuals(Tp) - residuals(Tm)) / (2 * h)
        fd_p[:, :, j] = (residuals(Tp, True) - residuals(Tm, True)) / (2 * h)
    scale = np.abs(fd).max()
    assert scale > 1.0                       # a deflection of more than sigma per unit s: a real test
    np.testing.assert_allclose(B, fd, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(P, fd_p, rtol=0, atol=1e-6 * scale)
    assert np.all(B[2] == 0) and np.all(P[2] == 0)
    # the geometry blocks of the same poses are the plan model's, in the same row layout: a calibration under
    # load fits the forward objective (the IWR's default for unloaded full poses is the inverse one)
    assert pm.objective == "forward" and pm.blocks(c).shape[:2] == B.shape[:2]


# ----------------------------------------------------------------------------- without loads: as before
#: ``plan_poses(fam, rob, 12, candidates=300, heldout=50, seed=5, curve_points=2, n_random=3)`` by the code
#: before loads (commit a55fe0d): the chosen candidates, the predicted rms, the random sets', the curve's (m).
BEFORE = {"iwr": ([152, 124, 201, 123, 177, 199, 271, 167, 41, 216, 86, 275], 9.012951374774675e-06,
                  [1.6314358180379816e-05, 1.4819053138839893e-05, 1.3343728786712816e-05],
                  [2.080396672671314e-05, 9.012951374774675e-06, 3.825820284503463e-06]),
          "serial": ([236, 16, 18, 250, 120, 215, 54, 82, 289, 207, 264, 39], 3.6363345806942184e-06,
                     [4.712838702767726e-06, 4.3980750787336134e-06, 4.08758170826712e-06],
                     [8.903842270682974e-06, 3.6363345806942184e-06, 2.4793468587150187e-06])}


def test_without_loads_the_plan_is_the_one_before_loads(family):
    """No ``loads``: the chosen candidates and every number as before loads existed; a list of the zero
    load alone with ``--stiffness none`` plans exactly that plan's poses with the forward objective."""
    fam, rob = family.fam, family.rob
    kw = dict(candidates=300, heldout=50, seed=5, curve_points=2, n_random=3)
    res = plan_poses(fam, rob, 12, **kw)
    chosen, pred, rnd, curve = BEFORE[family.name]
    assert res.chosen.tolist() == chosen and res.loads is None and res.wrenches() is None
    np.testing.assert_allclose([res.predicted_rms_m, *res.random_rms_m], [pred, *rnd], rtol=1e-9)
    np.testing.assert_allclose([c["plan_rms_m"] for c in res.curve], curve, rtol=1e-9)
    assert "loads" not in res.to_dict() and not any("load" in line for line in res.lines())
    fwd = plan_poses(fam, rob, 12, objective="forward", **kw)
    zero = plan_poses(fam, rob, 12, loads=np.zeros((1, 6)), stiffness="none", **kw)
    assert zero.chosen.tolist() == fwd.chosen.tolist()
    assert zero.predicted_rms_m == pytest.approx(fwd.predicted_rms_m, rel=1e-12)
    assert np.all(zero.wrenches() == 0) and zero.wrenches().shape == (12, 6)


# ----------------------------------------------------------------------------- (b) identifiable or not
def test_planned_loads_make_the_stiffnesses_identifiable_and_the_zero_load_does_not(family):
    fam, rob, L = family.fam, family.rob, family.loads
    kw = dict(candidates=700, heldout=60, seed=1, curve_points=0, n_random=8)
    res = plan_poses(fam, rob, 20, loads=L, **kw)
    lp, pb = res.loads, res.problem
    assert lp is not None and lp.identified == tuple(range(family.n_s))
    assert pb.candidates.n == 100 * 7 and np.array_equal(wrench_of(pb.candidates)[:7], L)    # 100 configurations
    W = res.wrenches()
    rows = load_rows(W, L)
    assert sum(r != 1 for r in rows) >= 15 and len(set(rows) - {1}) >= 4        # mostly loaded, several loads
    assert res.predicted_rms_m < res.random_median_m
    names = [p.kind for p in pb.parameters]
    assert names.count("compliance") == family.n_s
    text = "\n".join(res.lines())
    assert f"the planned loads determine {family.first_word}" in text and "not determined" not in text
    assert "loaded" in text and "predicted std of the relative compliances" in text
    d = res.to_dict()["loads"]
    assert d["wrench"] == W.tolist() and d["list"] == L.tolist() and d["load_row"] == rows
    assert d["stiffness"] == "all" and all(c["identified"] and 0 < c["predicted_std_s"] < 0.2 for c in d["compliances"])
    # the zero load alone: the same poses can tell no stiffness; the plan says so and fits the geometry alone
    zero = plan_poses(fam, rob, 20, loads=L[:1], **kw)
    assert zero.loads is not None and zero.loads.identified == ()
    assert len(zero.problem.idx) == len(pb.idx) - family.n_s
    ztext = "\n".join(zero.lines())
    assert "the planned loads determine no stiffness" in ztext and f"held at nominal, as calibrate would): " \
        f"{family.first_word}" in ztext
    assert not any(c["identified"] for c in zero.to_dict()["loads"]["compliances"])
    # --stiffness: the others held at nominal, in words
    other = plan_poses(fam, rob, 20, loads=L, stiffness=family.other_choice, **kw)
    assert len(other.loads.identified) == family.other_free
    assert len(other.problem.idx) == len(zero.problem.idx) + family.other_free
    assert f"held at nominal by --stiffness {family.other_choice}" in "\n".join(other.lines())


# ----------------------------------------------------------------------------- (c) end to end
def _achieved(fam, rob, poses, heldout, seed: int, tmp_path) -> float:
    """:func:`iwr_calib.jobs.plan_check.achieved_rms` (the measurement CSV read back, calibrated under load,
    saved and loaded, predicted), and the loads of the CSV it wrote are the planned ones."""
    from iwr_calib.jobs.plan_check import achieved_rms

    rms = achieved_rms(fam, rob, poses, heldout, seed, tmp_path)
    data = fam.read_data(rob, str(tmp_path / f"measured{seed}.csv"))
    assert data.wrench is not None and np.array_equal(data.wrench, wrench_of(poses))   # the loads reach the calibration
    return rms


def test_calibrations_on_planned_loads_reach_the_predicted_loaded_accuracy(family, tmp_path):
    """Simulated robots (random geometry errors, secret stiffnesses) measured on the planned (configuration,
    load) pairs and on a random set of pairs, calibrated under load: the held-out loaded-pose error
    achieved is the predicted one (pooled over 2 seeds x (plan + 1 random set), between 0.6 and 1.5).

    Seen when written: pooled 1.01 (IWR; per set 0.70-1.31) and 0.97 (UR5; 0.88-1.10);
    benchmarks/plan_loads.py (5 seeds x (plan + 3 random sets)): 1.01 and 0.96 (docs/planning.md)."""
    fam, rob = family.fam, family.rob
    achieved, predicted = [], []
    for seed in (0, 1):
        res = plan_poses(fam, rob, 20, candidates=600, heldout=60, seed=seed, curve_points=0, n_random=6,
                         loads=family.loads)
        pb = res.problem
        idx = np.random.default_rng(70 + seed).choice(pb.candidates.n, 20, replace=False)
        for k, (chosen, pred) in enumerate(((res.chosen, res.predicted_rms_m), (idx, pb.predicted_rms(idx)))):
            achieved.append(_achieved(fam, rob, pb.candidates.take(chosen), pb.heldout, 10 * seed + k, tmp_path))
            predicted.append(pred)
    achieved_a, predicted_a = np.array(achieved), np.array(predicted)
    pooled = float(np.sqrt(np.mean(achieved_a ** 2) / np.mean(predicted_a ** 2)))
    assert 0.6 < pooled < 1.5, (pooled, achieved, predicted)
    assert np.all(achieved_a < 3e-5)           # the deflections (0.1-1 mm) are calibrated away


# ----------------------------------------------------------------------------- the command, (d) bad files
def _write(path, text: str):
    path.write_text(text)
    return str(path)


def test_plan_command_with_loads_writes_the_wrench_columns(family, tmp_path, capsys):
    """OUT gets fx..mz (read back as the measurement file's loads), plan.json the loads of every pose; the
    plan used as --fixed keeps its poses' loads."""
    fam, rob, L = family.fam, family.rob, family.loads
    loads = _write(tmp_path / "loads.csv", "fx,fy,fz,mx,my,mz\n" + "\n".join(",".join(f"{v:g}" for v in r) for r in L))
    out = tmp_path / "plan.csv"
    assert main(["plan", *family.robot_args, "--poses", "15", "--out", str(out), "--candidates", "350",
                 "--curve-points", "0", "--loads", loads, "--report"]) == 0
    text = capsys.readouterr().out
    assert f"loads: 7 from {loads} (1 without load)" in text and f"determine {family.first_word}" in text
    header = out.read_text().splitlines()[0].split(",")
    assert header == list(fam.reading_names(rob)) + list(WRENCH)
    data = fam.read_data(rob, str(out), need_measurements=False)
    d = json.loads((tmp_path / "plan.json").read_text())
    assert data.wrench is not None and np.array_equal(data.wrench, np.array(d["loads"]["wrench"]))
    assert d["loads"]["source"] == loads and d["settings"]["loads"] == loads and len(d["loads"]["wrench"]) == 15
    assert all(r is not None for r in d["loads"]["load_row"])
    page = (tmp_path / "plan_report.html").read_text()
    assert "<th>fx</th>" in page and f"Stiffness: the planned loads determine {family.first_word}" in page
    more = tmp_path / "more.csv"
    assert main(["plan", *family.robot_args, "--poses", "10", "--out", str(more), "--candidates", "350",
                 "--curve-points", "0", "--loads", loads, "--fixed", str(out)]) == 0
    capsys.readouterr()
    kept = json.loads((tmp_path / "more.json").read_text())["loads"]["wrench"][:15]
    assert kept == d["loads"]["wrench"]


@pytest.mark.parametrize("content,words", [
    (None, "no such file"),
    ("", "the file is empty"),
    ("fx,fy,fz,mx,my,mz\n", "no loads"),
    ("Fx,fy,fz,mx,my,mz\n1,0,0,0,0,0\n", "did you mean 'fx'"),
    ("fx,fy,fz,mx,my,mz,label\n1,0,0,0,0,0,a\n", "'label' is not a load column"),
    ("fx,fy,fz\n1,0,0\n", "column(s) mx,my,mz missing"),
    ("fx,fy,fz,mx,my,fx\n1,0,0,0,0,0\n", "appears twice"),
    ("fx,fy,fz,mx,my,mz\n0,0,0,0,0,0\n100,0,abc,0,0,0\n", "row 2, column fz: 'abc' is not a number"),
    ("fx,fy,fz,mx,my,mz\n100,0,nan,0,0,0\n", "row 1, column fz: 'nan' is not a finite number"),
    ("fx;fy;fz;mx;my;mz\n1,5;0;0;0;0;0\n", "decimal separator"),
    ("fx,fy,fz,mx,my,mz\n100,0,,0,0,0\n", "row 1, column fz: empty cell"),
    ("fx,fy,fz,mx,my,mz\n100,0,0,0,0\n", "row 1: 5 cells"),
    ("fx,fy,fz,mx,my,mz\n0,0,0,0,0,0\n\n100,0,0,0,0,0\n100,0,0,0,0,0\n", "row 4: the same load as row 3"),
])
def test_bad_loads_files_are_one_line_errors(family, tmp_path, capsys, content, words):
    path = tmp_path / "loads.csv"
    if content is not None:
        path.write_text(content)
    out = tmp_path / "plan.csv"
    assert main(["plan", *family.robot_args, "--poses", "12", "--out", str(out), "--loads", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("iwr-calib: error:") and words in err[0], err
    assert str(path) in err[0] and not out.exists()


def test_plan_option_mistakes_under_load(family, tmp_path, capsys):
    ok = _write(tmp_path / "loads.csv", "fx,fy,fz,mx,my,mz\n0,0,0,0,0,0\n100,0,0,0,0,0\n")
    out = str(tmp_path / "plan.csv")
    wrong = "legs" if family.name == "serial" else None
    cases = [(["--stiffness", "all"], "--stiffness: only with --loads"),
             (["--loads", ok, "--candidates", "15"], "raise --candidates to at least 20")]
    if wrong:
        cases.append((["--loads", ok, "--stiffness", wrong], "serial robots take all or none"))
    for extra, words in cases:
        assert main(["plan", *family.robot_args, "--poses", "12", "--out", out, *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and words in err[0], err
    if family.name == "iwr":
        with pytest.raises(Exception, match="forward objective"):
            plan_poses(family.fam, family.rob, 12, objective="inverse", loads=np.zeros((1, 6)), candidates=50)


def test_axis_loads_are_none_then_each_force_and_moment_axis():
    expected = np.array([[0, 0, 0, 0, 0, 0], [3, 0, 0, 0, 0, 0], [0, 3, 0, 0, 0, 0], [0, 0, -3, 0, 0, 0],
                         [0, 0, 0, 2, 0, 0], [0, 0, 0, 0, 2, 0], [0, 0, 0, 0, 0, 2]], dtype=float)
    np.testing.assert_array_equal(axis_loads(3.0, 2.0), expected)
