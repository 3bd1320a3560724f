"""Measurement planning (issue 17): design updates, the planning problem of every family, files, report.

The design's linear algebra and the engine's closed forms first; then what every robot family
shares (the ``family`` fixture: the IWR and a serial UR5): commandable, reproducible plans whose
prediction is the linearised covariance, kept poses and ``--exclude``, declared targets, extra
Jacobian columns, the command's files and report.  What only the IWR does is at the end (the
hexapod's condition, carriage exclusion, leg-reading noise, simulated calibrations on the plan);
serial robots' own tests are in ``tests/test_plan_serial.py``.
"""

from __future__ import annotations

import html
import itertools
import json
import re
from dataclasses import dataclass

import numpy as np
import pytest

from iwr_calib.calibrate.identify import calibrate
from iwr_calib.cli.app import main
from iwr_calib.errors import DataError, UserError
from iwr_calib.family.registry import resolve
from iwr_calib.measure.dataset import LASER_TRACKER, Dataset
from iwr_calib.iwr.simulation import add_noise, true_errors
from iwr_calib.measure.targets import Target
from iwr_calib.model import kinematics as K
from iwr_calib.plan import design as D
from iwr_calib.plan.campaign import plan_poses
from iwr_calib.plan.region import parse_region


# ----------------------------------------------------------------------------- design (linear algebra)
@pytest.mark.parametrize("criterion", ["d", "a", "e"])
@pytest.mark.parametrize("sign", [+1, -1])
def test_rank_k_changes_equal_recomputed_criteria(criterion, sign):
    rng = np.random.default_rng(3)
    F = rng.normal(size=(9, 3, 5))
    M = D.information(F) + 0.1 * np.eye(5)
    W = np.diag(rng.uniform(0.5, 2, 5)) if criterion == "a" else None
    got = D.changes(M, F, sign, criterion, W)
    base = D.criterion_value(M, criterion, W)
    want = [D.criterion_value(M + sign * F[i].T @ F[i], criterion, W) - base for i in range(len(F))]
    assert np.allclose(got, want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("criterion", ["d", "a", "e"])
def test_exchange_matches_exhaustive_search(criterion):
    """14 candidates, choose 5 (2002 sets): the plan is the best set or within 1 % of it, and
    never worse than the greedy start."""
    rng = np.random.default_rng(11)
    F = rng.normal(size=(14, 2, 4)) * rng.uniform(0.2, 2.0, size=(14, 1, 1))
    design = D.plan_design(F, 5, criterion=criterion, ridge=0.0)
    values = sorted(D.criterion_value(D.information(F[list(c)]), criterion) for c in itertools.combinations(range(14), 5))
    best = values[-1]
    assert design.value >= design.greedy_value - 1e-12
    assert design.value >= best - 0.01 * abs(best)
    assert design.value > np.percentile(values, 99)
    assert len(set(design.chosen.tolist())) == 5


def test_design_keeps_fixed_information():
    rng = np.random.default_rng(5)
    F = rng.normal(size=(30, 2, 4))
    fixed = 50.0 * np.outer([1, 0, 0, 0], [1, 0, 0, 0])      # parameter 1 already well measured
    a = D.plan_design(F, 4, criterion="d", fixed_information=fixed)
    M = fixed + D.information(F[a.chosen])
    assert np.isclose(a.value, D.criterion_value(M, "d"), rtol=1e-6)


# ----------------------------------------------------------------------------- engine (closed forms; mutation kills)
def test_covariance_with_a_prior_in_closed_form():
    """One parameter, 1-row blocks f_i, prior information P: white residuals give 1 / (sum f^2 + P);
    residual variances c_i give the sandwich (sum f^2 c + P) / (sum f^2 + P)^2 (by hand)."""
    from iwr_calib.plan.engine import DesignProblem

    f = np.array([1.0, 2.0, 3.0])
    c = np.array([0.5, 2.0, 1.5])
    P = 4.0
    G = np.array([[[1.0], [2.0], [2.0]]])                         # one held-out point, |G| = 3
    common = dict(identifiability=None, idx=np.arange(1), scale=np.ones(1), F=f.reshape(3, 1, 1),
                  Ff=np.zeros((0, 1, 1)), G=G, prior=np.array([[P]]))
    white = DesignProblem(C=None, Cf=None, **common)
    assert white.covariance(np.array([0, 2]))[0, 0] == pytest.approx(1 / (1 + 9 + P), rel=1e-12)
    assert white.predicted_rms(np.array([0, 2])) == pytest.approx(3 / np.sqrt(14.0), rel=1e-12)
    assert white.fixed_information()[0, 0] == pytest.approx(P, rel=1e-12)
    assert white.prediction_weight()[0, 0] == pytest.approx(9.0, rel=1e-12)    # sum G^2 / 1 point
    sand = DesignProblem(C=c.reshape(3, 1, 1), Cf=np.zeros((0, 1, 1)), **common)
    expect = (1 * 0.5 + 4 * 2.0 + 9 * 1.5 + P) / (1 + 4 + 9 + P) ** 2
    assert sand.covariance(np.arange(3))[0, 0] == pytest.approx(expect, rel=1e-12)


def test_column_scales_are_rms_column_norms_per_pose():
    """scaled_blocks: column norm / sqrt(n) by hand; 1 for a zero column."""
    from iwr_calib.plan.engine import scaled_blocks

    F = np.zeros((2, 2, 3))
    F[0, :, 0], F[1, :, 0] = [3.0, 0.0], [0.0, 4.0]                 # column norm 5
    F[1, 1, 1] = 2.0                                                # column norm 2
    np.testing.assert_allclose(scaled_blocks(F, 4), [5 / 2, 2 / 2, 1.0], rtol=1e-12)


# ----------------------------------------------------------------------------- every family
@dataclass
class Case:
    """A robot of one family and what its tests expect of it."""

    name: str
    robot_args: list            # --robot ... on the command line
    fam: object
    rob: object
    n_identifiable: int         # full model, full poses of the tool (tip) frame
    region: str                 # an --exclude of the family
    region_check: object        # (new readings) -> True when they respect ``region``
    hold: str                   # a bare --exclude name (held at its default, 0 here)
    hold_col: int
    tool: str                   # what the poses are of ("tool", "tip")
    robot_words: str            # the robot in the console summary
    targets: tuple              # three declared targets (point unknown, frame with a prior, point known)


def _targets(scale: float) -> tuple:
    def T(xyz):
        P = np.eye(4)
        P[:3, 3] = np.asarray(xyz) * scale
        return P

    return (Target("target1", 1, "point", T([0.1, 0.0, 0.05])),
            Target("target2", 2, "frame", T([-0.05, 0.09, 0.05]), std=(0.002, 0.01)),
            Target("target3", 3, "point", T([-0.05, -0.09, 0.05]), known=True))


@pytest.fixture(scope="module", params=["iwr", "serial"])
def family(request) -> Case:
    if request.param == "iwr":
        fam = resolve("iwr")
        return Case("iwr", [], fam, fam.load_robot("iwr"), 54, "q1=0.1,q3=0,q2=-0.25:-0.05",
                    lambda r: np.all(r[:, 0] == 0.1) and np.all(r[:, 2] == 0.0) and
                    np.all((r[:, 1] >= -0.25) & (r[:, 1] <= -0.05)), "q4", 3, "tool", "'iwr'", _targets(1.0))
    fam = resolve("ur5")
    return Case("serial", ["--robot", "ur5"], fam, fam.load_robot("ur5"), 30,
                "shoulder_pan_joint=0.3,elbow_joint=-1:1,wrist_3_joint",
                lambda r: np.all(r[:, 0] == 0.3) and np.all(np.abs(r[:, 2]) <= 1) and np.all(r[:, 5] == 0),
                "wrist_3_joint", 5, "tip", "serial robot 'ur5' (tip tool0)", _targets(0.5))


def _direct_rms(pb, chosen) -> float:
    """The held-out RMS position error of a set from the stacked blocks, by plain linear algebra
    (independent of the engine's einsums): ``A = F^T F + prior``, the sandwich ``A^-1 F^T C F A^-1``
    with the residual covariances on a block diagonal, ``trace(G cov G^T) / points``."""
    F = pb.F[chosen].reshape(-1, len(pb.idx))
    A = F.T @ F + pb.prior
    if pb.C is None:
        cov = np.linalg.inv(A)
    else:
        k = pb.per_pose
        C = np.zeros((len(F), len(F)))
        for i, j in enumerate(chosen):
            C[i * k:(i + 1) * k, i * k:(i + 1) * k] = pb.C[j]
        Ai = np.linalg.inv(A)
        cov = Ai @ (F.T @ C @ F + pb.prior) @ Ai
    G = pb.G.reshape(-1, len(pb.idx))
    return float(np.sqrt(np.trace(G @ cov @ G.T) / (len(G) // 3)))


def test_plans_are_commandable_reproducible_and_predicted(family):
    fam, rob = family.fam, family.rob
    kw = dict(candidates=300, heldout=50, curve_points=3, n_random=4)
    res = plan_poses(fam, rob, 12, seed=7, **kw)
    r = res.readings()
    names = fam.reading_names(rob)
    assert res.reading_names == names and r.shape == (12, len(names))
    ranges = fam.plan_region(rob).ranges
    lo, hi = np.array([ranges[k][0] for k in names]), np.array([ranges[k][1] for k in names])
    assert np.all((r >= lo) & (r <= hi))
    # the poses drawn and measured are the family's own forward kinematics of the readings
    pred = fam.predict(rob, None, r)
    assert np.all(pred.converged) and np.allclose(pred.tool, res.configurations.tool, atol=1e-9)
    again = plan_poses(fam, rob, 12, seed=7, **kw)
    assert np.array_equal(again.readings(), r) and again.curve == res.curve
    assert not np.allclose(plan_poses(fam, rob, 12, seed=8, candidates=300, heldout=50, curve_points=0,
                                      n_random=4).readings(), r)
    pb = res.problem
    assert len(pb.idx) == family.n_identifiable and pb.per_pose == 6
    sizes = [c["n_poses"] for c in res.curve]
    assert sizes == sorted(sizes) and 12 in sizes and sizes[0] == family.n_identifiable // 6
    plan_curve = [c["plan_rms_m"] for c in res.curve]
    assert all(a > b for a, b in zip(plan_curve, plan_curve[1:]))   # more poses, better
    assert res.predicted_rms_m == pytest.approx(_direct_rms(pb, res.chosen), rel=1e-9)
    idx = np.random.default_rng(0).choice(pb.candidates.n, 12, replace=False)
    assert pb.predicted_rms(idx) == pytest.approx(_direct_rms(pb, idx), rel=1e-9)
    assert res.predicted_rms_m < res.random_median_m
    d = res.to_dict()
    assert d["family"] == fam.name and d["readings"] == list(names) and d["n_identifiable"] == family.n_identifiable
    assert d["identifiable"] == [pb.all_parameters[i].name for i in pb.idx]
    assert family.robot_words in res.lines()[0] and "ratio" in res.lines()[1]
    with pytest.raises(DataError, match="too few"):
        plan_poses(fam, rob, family.n_identifiable // 6 - 1, candidates=100, heldout=20, curve_points=0)


def test_kept_poses_and_region(family):
    fam, rob = family.fam, family.rob
    region = parse_region(family.region, fam.plan_region(rob))
    assert parse_region(family.hold, fam.plan_region(rob)) == {family.hold: (0.0, 0.0)}
    base = plan_poses(fam, rob, 12, candidates=300, heldout=50, seed=1, curve_points=0, n_random=4)
    keep = base.configurations
    res = plan_poses(fam, rob, 10, candidates=300, heldout=50, seed=2, region=region, fixed=keep, curve_points=0,
                     n_random=4, position_only=True)
    r = res.readings()
    assert res.n_fixed == 12 and len(r) == 22 and np.array_equal(r[:12], keep.readings)
    assert family.region_check(r[12:])
    assert res.problem.per_pose == 3 and res.problem.objective == "forward" and res.problem.position_only
    assert res.predicted_rms_m < res.random_median_m
    assert np.array_equal(res.configurations.tool[:12], keep.tool)
    with pytest.raises(UserError, match="range of"):
        parse_region(f"{fam.reading_names(rob)[0]}=50", fam.plan_region(rob))
    with pytest.raises(UserError, match="given twice"):
        parse_region(f"{family.hold},{family.hold}=0", fam.plan_region(rob))


def test_declared_targets(family):
    """A point of unknown placement, a frame with a prior, a known point: 3 + 6 + 3 rows per pose;
    the known target's placement is held, the prior's information is in the problem, the plan
    beats random sets; position-only with targets is refused (their kinds say what is measured)."""
    fam, rob, tg = family.fam, family.rob, family.targets
    res = plan_poses(fam, rob, 10, candidates=300, heldout=50, seed=0, curve_points=0, n_random=6, targets=tg)
    pb = res.problem
    assert pb.objective == "forward" and pb.per_pose == 12 and pb.G.shape[1] == 9
    names = [p.element for p in pb.parameters]
    assert "target3" not in names and sum(e == "target1" for e in names) == 3
    frame = [i for i, j in enumerate(pb.idx) if pb.all_parameters[j].element == "target2"]
    assert len(frame) >= 3
    prior = np.diag(pb.prior)
    sigma = np.array([0.01 if pb.all_parameters[pb.idx[i]].unit == "rad" else 0.002 for i in frame])
    np.testing.assert_allclose(prior[frame], 1.0 / (sigma * pb.scale[frame]) ** 2, rtol=1e-12)
    assert np.count_nonzero(prior) == len(frame)                     # the prior is the frame target's only
    assert res.predicted_rms_m < res.random_median_m
    assert [t["kind"] for t in res.to_dict()["settings"]["targets"]] == ["point", "frame", "point"]
    with pytest.raises(UserError, match="position-only"):
        plan_poses(fam, rob, 10, candidates=50, heldout=10, targets=tg, position_only=True)


def test_extra_columns_enter_the_problem(family):
    """Per-candidate extra Jacobian columns (the hook for loads): a column that repeats one of the
    model's identifiable columns is not identifiable beside it; an independent one is, with its
    own prior, and its block is the extra column scaled by its RMS norm per pose."""
    from iwr_calib.calibrate.parameters import Parameter
    from iwr_calib.plan.problem import build_problem

    fam, rob = family.fam, family.rob
    from iwr_calib.plan.campaign import PlanOptions

    opts = PlanOptions()
    pm = fam.plan_model(rob, opts)
    cand = fam.plan_candidates(rob, 200, np.random.default_rng(0), None, opts)
    held = fam.plan_candidates(rob, 20, np.random.default_rng(1), None, opts)
    plain = build_problem(pm, cand, held)
    N = plain.identifiability.null_space                      # a parameter no lost direction involves
    j = int(next(i for i in plain.idx if not np.any(N[i])))
    rng = np.random.default_rng(2)
    cand.extra["w"], held.extra["w"] = rng.normal(size=(cand.n, 6)), rng.normal(size=(held.n, 6))
    assert np.array_equal(cand.take([3, 1]).extra["w"], cand.extra["w"][[3, 1]])
    assert cand.take([0]).then(cand.take([2])).extra["w"].shape == (2, 6)

    class Extra:                                # columns from a per-candidate value, as a load's would be
        parameters = (Parameter("q1", "offset"), Parameter("extra", "offset"))
        prior_std = np.array([np.inf, 0.5])

        def blocks(self, c):
            own = pm.blocks(c)[:, :, j:j + 1]
            return np.concatenate([2.0 * own, c.extra["w"][:, :, None]], axis=-1)

        def position_blocks(self, c):
            return np.zeros((c.n, pm.position_blocks(c).shape[1], 2))

    pb = build_problem(pm, cand, held, extra=[Extra()])
    n_model = len(pm.parameters)
    assert len(pb.all_parameters) == n_model + 2 and pb.all_parameters[-1].element == "extra"
    assert len(pb.idx) == len(plain.idx) + 1
    assert n_model + 1 in pb.idx.tolist()
    assert (j in pb.idx.tolist()) != (n_model in pb.idx.tolist())       # one of the two repeated columns
    k = pb.idx.tolist().index(n_model + 1)
    rnd = cand.extra["w"]
    s = np.linalg.norm(rnd) / np.sqrt(cand.n)
    np.testing.assert_allclose(pb.F[:, :, k], rnd / s, rtol=1e-12)
    assert pb.prior[k, k] == pytest.approx(1.0 / (0.5 * s) ** 2, rel=1e-12)
    assert np.all(pb.G[:, :, k] == 0)


def _self_contained(page: str) -> None:
    assert page.startswith("<!DOCTYPE html>")
    outer = re.sub(r'srcdoc="[^"]*"', 'srcdoc=""', page)                # the page itself, without the scene
    assert "<script" not in outer.lower() and "<link" not in outer.lower()
    assert not re.search(r"<(?:img|iframe)[^>]+\ssrc\s*=\s*[\"'](?!data:)", outer, re.IGNORECASE)


def test_plan_command_writes_files_and_refuses_mistakes(family, tmp_path, capsys):
    fam, rob = family.fam, family.rob
    names = list(fam.reading_names(rob))
    out = tmp_path / "plan.csv"
    args = ["plan", *family.robot_args, "--poses", "12", "--out", str(out), "--candidates", "300", "--curve-points",
            "3", "--seed", "4", "--report"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "predicted held-out position error" in text and "ratio" in text and family.robot_words in text
    lines = out.read_text().splitlines()
    assert lines[0] == ",".join(names) and len(lines) == 13
    d = json.loads((tmp_path / "plan.json").read_text())
    assert d["family"] == fam.name and d["n_poses"] == 12 and d["criterion"] == "d" and d["readings"] == names
    assert d["n_identifiable"] == family.n_identifiable and len(d["curve"]) >= 3
    assert d["predicted_rms_m"] < d["random_rms_m"]["median"]
    assert (tmp_path / "plan_curve.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "plan_curve.csv").read_text().startswith("n_poses,n_new,plan_rms_m,random_median_rms_m")
    page = (tmp_path / "plan_report.html").read_text()
    _self_contained(page)
    assert page.count('src="data:image/png;base64,') == 1                       # the curve
    for section in ("summary", "accuracy", "view", "poses", "identifiability", "settings"):
        assert f'<section id="{section}">' in page
    assert len(re.findall(r"<td class=\"l\">planned</td>", page)) == 12
    scene = html.unescape(re.search(r'<iframe[^>]*srcdoc="([^"]*)"', page).group(1))
    assert scene.startswith("<") and f"planned: 12 {family.tool} poses to measure" in scene
    assert f"random: 12 random {family.tool} positions" in scene
    # the plan read back as --fixed: kept in front of 10 new poses, a bare --exclude name held
    out2 = tmp_path / "more.csv"
    assert main(["plan", *family.robot_args, "--poses", "10", "--out", str(out2), "--candidates", "300",
                 "--curve-points", "0", "--fixed", str(out), "--exclude", family.hold, "--view"]) == 0
    capsys.readouterr()
    page = (tmp_path / "more_view.html").read_text()
    assert page.startswith("<") and f"planned: 22 {family.tool} poses to measure (12 kept)" in page
    more = out2.read_text().splitlines()
    assert more[1:13] == lines[1:] and len(more) == 23
    assert all(float(row.split(",")[family.hold_col]) == 0.0 for row in more[13:])
    for bad, words in ((args, "already exists"), (args[:-1] + ["--exclude", f"{names[0]}=x", "--force"], "--exclude"),
                       (args[:-1] + ["--exclude", f"{names[0]}=0", "--units", "mm-deg", "--force"], "SI values"),
                       (["plan", *family.robot_args, "--poses", "3", "--out", str(tmp_path / "p.csv")], "too few")):
        assert main(bad) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("iwr-calib: error:") and words in err[0], err


def test_plan_report_and_scene(family, tmp_path):
    from iwr_calib.present.plan_report import write_plan_report
    from iwr_calib.present.plan_view import plan_scene

    res = plan_poses(family.fam, family.rob, 10, candidates=200, heldout=30, seed=0, curve_points=2, n_random=3)
    path = write_plan_report(res, tmp_path / "r.html")
    page = path.read_text()
    _self_contained(page)
    assert page.count('src="data:image/png;base64,') == 1 and f"({res.robot_kind})" in page
    scene = html.unescape(re.search(r'<iframe[^>]*srcdoc="([^"]*)"', page).group(1))
    want = plan_scene(res, seed=0)
    ref = want.static_html()                     # the same scene (meshcat's object uuids differ)
    assert abs(len(scene) - len(ref)) < 1e-3 * len(ref) and f"planned: 10 {family.tool} poses to measure" in scene
    assert f"iwr-calib: {family.rob.name}, 10 planned vs 10 random poses" in scene
    paths = want.object_paths()
    assert sum(p.startswith("/meshcat/planned/") and p.endswith("/point") for p in paths) == 10
    assert sum(p.startswith("/meshcat/random/") and p.endswith("/point") for p in paths) == 10
    assert any(p.startswith("/meshcat/robot/") for p in paths)
    assert len(re.findall(r"<td class=\"l\">planned</td>", page)) == 10
    with pytest.raises(Exception, match="exists"):
        write_plan_report(res, path)


# ----------------------------------------------------------------------------- the IWR's own
@pytest.fixture(scope="module")
def iwr():
    fam = resolve("iwr")
    return fam, fam.load_robot("iwr")


def _conf(c):
    """``(q, legs, T_M_T)`` of planned IWR poses."""
    return c.readings[:, :4], c.readings[:, 4:], c.tool


def _achieved(pb, em, rng, idx, robot) -> float:
    """Held-out RMS position error after calibrating a random true robot on candidates ``idx``."""
    gt = em.geometry(true_errors(em, "random", rng))
    q, legs, T0 = _conf(pb.candidates.take(idx))
    hq, hl, hT = _conf(pb.heldout)
    T = K.tool_poses(gt, q, legs, T0).T_M_T
    data = Dataset(q=q, legs=legs, T_M_T=add_noise(T, LASER_TRACKER, rng))
    cal = calibrate(robot, data, reject_outliers=False)
    t_true = K.tool_poses(gt, hq, hl, hT).T_M_T[:, :3, 3]
    t_cal = K.tool_poses(cal.geometry, hq, hl, hT).T_M_T[:, :3, 3]
    return float(np.sqrt(np.mean(np.sum((t_true - t_cal) ** 2, axis=1))))


def test_planned_poses_beat_random_sets_and_predictions_hold(iwr):
    """Calibrating simulated robots (random errors, laser-tracker noise) on the planned poses vs
    on random sets of the same size from the same candidates; 2 seeds x (plan + 3 random sets).

    The numbers it sees are benchmarks/plan_iwr.json's ``achieved_test`` (regenerated by
    benchmarks/plan_iwr.py; docs/planning.md quotes them, tests/test_plan_quotes.py checks the quotes)."""
    fam, robot = iwr
    achieved, predicted, ratios = [], [], {}
    for n in (15, 30):
        plan_err, rand_err = [], []
        for seed in (0, 1):
            res = plan_poses(fam, robot, n, candidates=1000, heldout=200, seed=seed, curve_points=0, n_random=10)
            pb = res.problem
            assert res.predicted_rms_m < 0.8 * res.random_median_m
            rng = np.random.default_rng(1000 + seed)
            a = _achieved(pb, pb.model.em, rng, res.chosen, robot)
            plan_err.append(a)
            achieved.append(a)
            predicted.append(res.predicted_rms_m)
            for _ in range(3):
                idx = rng.choice(pb.candidates.n, n, replace=False)
                a = _achieved(pb, pb.model.em, rng, idx, robot)
                rand_err.append(a)
                achieved.append(a)
                predicted.append(pb.predicted_rms(idx))
        ratios[n] = np.median(plan_err) / np.median(rand_err)
    assert ratios[15] < 0.8, ratios
    assert ratios[30] < 0.9, ratios
    achieved, predicted = np.array(achieved), np.array(predicted)
    pooled = np.sqrt(np.mean(achieved ** 2) / np.mean(predicted ** 2))
    assert 0.7 < pooled < 1.3, pooled
    assert 0.7 < np.median(achieved / predicted) < 1.3


def test_iwr_candidates_close_from_home_away_from_singular_hexapod_poses(iwr):
    from iwr_calib.iwr.planning import hexapod_condition

    fam, robot = iwr
    res = plan_poses(fam, robot, 12, candidates=400, heldout=50, seed=7, curve_points=0, n_random=4,
                     max_condition=10.0)
    q, legs, T = _conf(res.configurations)
    fk = K.tool_poses(robot.geometry, q, legs, raise_on_failure=False)   # from the home pose
    assert np.all(fk.converged)
    assert np.allclose(fk.T_M_T, T, atol=1e-9)
    cond = hexapod_condition(robot.geometry, q, fk.T_M_T)
    assert np.all(cond <= 10.0) and np.allclose(res.to_dict()["hexapod_condition"], cond, rtol=1e-9)
    assert res.settings["max_condition"] == 10.0
    # the condition number by its definition: singular values of the leg Jacobian, rotations scaled
    X = np.linalg.inv(K.carriage_poses(robot.geometry, q[:1])) @ T[:1]
    J = K.platform_jacobian(robot.geometry, X)[0].copy()
    J[:, 3:] /= np.mean(np.linalg.norm(robot.geometry.B, axis=1))
    s = np.linalg.svd(J, compute_uv=False)
    assert cond[0] == pytest.approx(s[0] / s[-1], rel=1e-9)


def test_iwr_carriage_exclusion_and_forward_objective(iwr):
    fam, robot = iwr
    rules = fam.plan_region(robot)
    region = parse_region("q1=0.1,q3=0,q2=-0.25:-0.05", rules)
    assert region == {"q1": (0.1, 0.1), "q3": (0.0, 0.0), "q2": (-0.25, -0.05)}
    assert parse_region("q4,l2=0.4:0.45", rules) == {"q4": (0.0, 0.0), "l2": (0.4, 0.45)}
    base = plan_poses(fam, robot, 20, candidates=300, heldout=50, seed=1, curve_points=0, n_random=4)
    keep = base.configurations
    res = plan_poses(fam, robot, 25, candidates=300, heldout=50, seed=2, region=region, fixed=keep, curve_points=0,
                     n_random=4, objective="forward", position_only=True)
    r = res.readings()
    assert res.n_fixed == 20 and np.array_equal(r[:20], keep.readings)
    new = r[20:]
    assert np.all(new[:, 0] == 0.1) and np.all(new[:, 2] == 0.0) and np.all((new[:, 1] >= -0.25) & (new[:, 1] <= -0.05))
    # a plan that reuses the 20 kept poses predicts better than those 20 alone with 25 random others
    assert res.predicted_rms_m < res.random_median_m
    assert res.problem.per_pose == 3 and res.problem.objective == "forward"
    with pytest.raises(UserError, match="q9"):
        parse_region("q9=1", rules)
    with pytest.raises(UserError, match="range of q1"):
        parse_region("q1=5", rules)
    with pytest.raises(UserError, match="l1"):
        parse_region("l1=0.4", rules)                   # a leg cannot be held at one reading
    with pytest.raises(UserError, match="unknown objective"):
        plan_poses(fam, robot, 10, candidates=50, heldout=10, objective="legs")


def test_exactly_the_minimum_number_of_poses_is_planned(iwr):
    """Full model: 54 identifiable parameters, 6 residuals per pose -> 54 / 6 = 9 poses at least."""
    fam, robot = iwr
    res = plan_poses(fam, robot, 9, candidates=100, heldout=20, curve_points=0, n_random=2)
    assert len(res.readings()) == 9 and np.isfinite(res.predicted_rms_m)
    with pytest.raises(DataError, match="plan at least 9"):
        plan_poses(fam, robot, 8, candidates=100, heldout=20, curve_points=0)


def test_iwr_plan_for_declared_targets_predicts_the_calibration(iwr):
    """Three reflectors with unknown placements (targets API): the plan uses their Jacobians; a
    calibration with the targets (forward objective) on the plan and on a random set is as
    accurate, at the held-out reflector positions, as predicted (pooled, within 30 %)."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.measure import targets as TG

    fam, robot = iwr

    def point(i, xyz):
        T = np.eye(4)
        T[:3, 3] = xyz
        return TG.Target(f"target{i}", i, "point", T)

    tg = (point(1, [0.1, 0.0, 0.05]), point(2, [-0.05, 0.09, 0.05]), point(3, [-0.05, -0.09, 0.05]))
    res = plan_poses(fam, robot, 15, candidates=500, heldout=100, seed=0, curve_points=0, n_random=10, targets=tg)
    pb = res.problem
    assert pb.objective == "forward" and pb.per_pose == 9
    assert sum(p.element.startswith("target") for p in pb.model.em.parameters) == 9
    assert res.predicted_rms_m < 0.8 * res.random_median_m
    with pytest.raises(UserError, match="not supported"):
        plan_poses(fam, robot, 15, candidates=50, heldout=10, targets=tg, leg_noise=1e-5)
    em = EM.make_error_model("full", robot.geometry, robot.config)
    rng = np.random.default_rng(50)
    achieved, predicted = [], []
    hq, hl, hT = _conf(pb.heldout)
    for idx in (res.chosen, rng.choice(pb.candidates.n, 15, replace=False)):
        q, legs, T0 = _conf(pb.candidates.take(idx))
        gt = em.geometry(true_errors(em, "random", rng))
        P = np.array([t.placement for t in tg])
        P[:, :3, 3] += rng.normal(0, 1e-3, (3, 3))                 # the true reflector positions
        T = K.tool_poses(gt, q, legs, T0).T_M_T
        data = Dataset(q=q, legs=legs, targets=TG.observe(T, tg, P, sigma_p=LASER_TRACKER.position, rng=rng))
        cal = calibrate(robot, data, reject_outliers=False)
        t_true = K.tool_poses(gt, hq, hl, hT).T_M_T
        t_cal = K.tool_poses(cal.geometry, hq, hl, hT).T_M_T
        p_true = np.einsum("nij,kj->nki", t_true[:, :3], np.c_[P[:, :3, 3], np.ones(3)])
        p_cal = np.einsum("nij,kj->nki", t_cal[:, :3], np.c_[cal.geometry.targets[:, :3, 3], np.ones(3)])
        achieved.append(np.mean(np.sum((p_true - p_cal) ** 2, axis=-1)))
        predicted.append(pb.predicted_rms(idx) ** 2)
    ratio = np.sqrt(np.sum(achieved) / np.sum(predicted))
    assert 0.7 < ratio < 1.3, ratio


def test_prediction_with_leg_reading_noise(iwr):
    """Leg readings with noise (1e-5 m, three times the pose noise): the sandwich covariance of the
    inverse fit predicts the achieved held-out error (plan + 3 random sets, pooled, within 30 %),
    and more than without leg noise."""
    fam, robot = iwr
    res = plan_poses(fam, robot, 30, candidates=600, heldout=150, seed=3, curve_points=0, n_random=5, leg_noise=1e-5)
    quiet = plan_poses(fam, robot, 30, candidates=600, heldout=150, seed=3, curve_points=0, n_random=5)
    pb = res.problem
    assert res.predicted_rms_m > 1.5 * quiet.predicted_rms_m
    assert res.to_dict()["leg_noise_m"] == 1e-5
    em, rng = pb.model.em, np.random.default_rng(9)
    hq, hl, hT = _conf(pb.heldout)
    achieved, predicted = [], []
    for idx in [res.chosen] + [rng.choice(pb.candidates.n, 30, replace=False) for _ in range(3)]:
        q, legs0, T0 = _conf(pb.candidates.take(idx))
        gt = em.geometry(true_errors(em, "random", rng))
        T = K.tool_poses(gt, q, legs0, T0).T_M_T
        legs = K.leg_lengths(gt, q, T) + rng.normal(0, 1e-5, (30, 6))
        cal = calibrate(robot, Dataset(q=q, legs=legs, T_M_T=add_noise(T, LASER_TRACKER, rng)),
                        reject_outliers=False)
        p_true = K.tool_poses(gt, hq, hl, hT).T_M_T[:, :3, 3]
        p_cal = K.tool_poses(cal.geometry, hq, hl, hT).T_M_T[:, :3, 3]
        achieved.append(np.mean(np.sum((p_true - p_cal) ** 2, axis=1)))
        predicted.append(pb.predicted_rms(idx) ** 2)
    ratio = np.sqrt(np.sum(achieved) / np.sum(predicted))
    assert 0.7 < ratio < 1.3, ratio


def test_iwr_plan_command_refuses_serial_options_and_draws_meshes(tmp_path, capsys, iwr):
    from iwr_calib.present.plan_view import plan_scene

    fam, robot = iwr
    for bad, words in ((["--tip", "tool0"], "--tip"), (["--model", "offsets"], "offsets")):
        assert main(["plan", "--poses", "10", "--out", str(tmp_path / "x.csv"), *bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("iwr-calib: error:") and words in err[0], err
    assert not (tmp_path / "x.csv").exists()
    res = plan_poses(fam, robot, 10, candidates=100, heldout=20, seed=0, curve_points=0, n_random=2)
    paths = plan_scene(res, seed=0).object_paths()
    assert any(p.startswith("/meshcat/robot/") and "/visuals/" in p for p in paths)
    assert "/meshcat/frames/M" in " ".join(paths)
