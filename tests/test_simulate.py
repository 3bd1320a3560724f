"""``iwr-calib simulate`` for every robot family (issue 24: one job, :mod:`iwr_calib.jobs.simulate`).

Over both families (the ``family`` fixture: the IWR and a UR5), against computations written here:

* the truth file reproduces its true poses through an independent forward kinematics (the IWR:
  Newton on the legs of its ``true_geometry`` config, where the simulation sampled poses and
  solved for the legs; serial: the 4x4 products of :class:`test_serial_cli.Chain`);
* the written measurements carry the stated noise: the sample mean and standard deviation of the
  residuals against the true model are within 4.5 standard errors of 0 and sigma (standard error
  of a sample std of ``n`` normal values: ``sigma / sqrt(2 n)``), for positions and rotations, for
  the tool frame and for measured targets;
* ``--missing F`` leaves the expected fraction of readings unseen (``F - F^K / K`` for ``K``
  targets, every row keeps one; within 4.5 binomial standard errors), each target's cells all
  empty or all filled;
* the same seed gives the same files byte for byte, another seed other files;
* every output is checked before any work, bad options are one line (exit 2) and write nothing;
* the job and the library experiments are the same numbers (the IWR's files are those of
  :func:`iwr_calib.iwr.simulation.simulate` + ``write_dataset``; serial ones those of
  :func:`iwr_calib.serial.simulate.simulate_serial`);
* the old module name ``iwr_calib.measure.simulate`` is the moved module.

Each family's own: the IWR's leg noise and preset/random error tolerances, targets calibrated
end to end; serial robots' refusals (tests/test_serial_report.py, test_serial_simulate_targets.py).
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from iwr_calib.cli.app import main
from cli_run import ok, run

READ = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]
SIGMA, SIGMA_ROT = 20e-6, 40e-6
YAML = """targets:
  - name: target1
    kind: point
    xyz: [0.06, 0.0, 0.02]
  - name: target2
    kind: frame
    xyz: [-0.03, 0.07, 0.01]
    quat: [0, 0, 0.3826834, 0.9238795]
  - name: target4
    kind: point
    xyz: [0.0, -0.05, 0.05]
"""


def rows_of(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def cells(rows, cols) -> np.ndarray:
    return np.array([[float(r[c]) if r[c] != "" else np.nan for c in cols] for r in rows])


def poses(items) -> np.ndarray:
    T = np.repeat(np.eye(4)[None], len(items), axis=0)
    T[:, :3, :3] = Rotation.from_quat([p["quat"] for p in items]).as_matrix()
    T[:, :3, 3] = [p["xyz"] for p in items]
    return T


def assert_normal(res: np.ndarray, sigma: float) -> None:
    """``res`` (any shape) looks like N(0, sigma^2) samples: mean and std within 4.5 standard errors."""
    res = np.asarray(res).ravel()
    n = res.size
    assert abs(res.mean()) < 4.5 * sigma / math.sqrt(n), (res.mean(), sigma, n)
    assert abs(res.std(ddof=1) / sigma - 1) < 4.5 / math.sqrt(2 * n), (res.std(ddof=1), sigma, n)


def rotation_residuals(R_true: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """Rotation vectors (rad) of ``R_true^T R_measured``: the noise about the frame's own axes."""
    return (Rotation.from_matrix(R_true).inv() * Rotation.from_quat(quat)).as_rotvec()


# ----------------------------------------------------------------------------- the two families
class IWRCase:
    name = "iwr"
    robot: list = []
    plain = True            # the tool frame in plain x,y,z,qx..qw columns

    def readings(self, rows) -> np.ndarray:
        return cells(rows, READ)

    def true_tool(self, truth, readings, declared: bool) -> np.ndarray:
        """Forward kinematics (Newton on the legs) of the truth's own robot config."""
        from iwr_calib.model import kinematics as K
        from iwr_calib.model.robot import load_robot_from_dict

        g = load_robot_from_dict(truth["true_geometry"]).geometry
        return K.tool_poses(g, readings[:, :4], readings[:, 4:]).T_M_T


class SerialCase:
    name = "serial"
    robot = ["--robot", "ur5"]
    plain = False           # the tip frame is target 1: x1..qw1

    def __init__(self):
        from iwr_calib.serial.load import load_serial

        self.rob = load_serial("ur5")

    def readings(self, rows) -> np.ndarray:
        return cells(rows, self.rob.joint_names)

    def true_tool(self, truth, readings, declared: bool) -> np.ndarray:
        """The independent chain at the truth's parameters; with declared targets the tip itself (no twist)."""
        from test_serial_cli import Chain

        theta = np.array([p["value"] for p in truth["parameters"]])
        n0 = 6 + 7 * self.rob.n_joints
        if declared:
            theta[n0:n0 + 6] = 0.0
        return Chain(self.rob).poses(theta, poses([truth["base"]])[0], readings)


@pytest.fixture(scope="module", params=["iwr", "serial"])
def family(request):
    if request.param == "serial":
        pytest.importorskip("example_robot_data")
        return SerialCase()
    return IWRCase()


def tool_columns(case, position_only=False) -> list[str]:
    k = "" if case.plain else "1"
    return [f"{c}{k}" for c in ("x", "y", "z")] + ([] if position_only else [f"{c}{k}" for c in ("qx", "qy", "qz", "qw")])


# ----------------------------------------------------------------------------- the tool frame
def test_truth_reproduces_its_poses_and_the_noise_has_the_stated_size(family, tmp_path, capsys):
    out = ok(capsys, "simulate", *family.robot, "--poses", 800, "--validation-poses", 20, "--noise",
             f"{SIGMA!r},{SIGMA_ROT!r}", "--seed", 4, "--out", tmp_path / "sim")
    assert f"simulated 800 identification + 20 validation poses of {family.name} robot" in out
    truth = json.loads((tmp_path / "sim" / "truth.json").read_text())
    assert truth["format"] == "iwr-calib/simulation-truth" and truth["version"] == 1 and truth["seed"] == 4
    assert truth["family"] == family.name and truth["errors"] == "random" and truth["model"] == "full"
    assert truth["noise"]["position_m"] == SIGMA and truth["noise"]["rotation_rad"] == SIGMA_ROT
    for name, n in (("identification", 800), ("validation", 20)):
        rows = rows_of(tmp_path / "sim" / f"{name}.csv")
        assert len(rows) == n and list(rows[0])[-7:] == tool_columns(family)
        q = family.readings(rows)
        T = family.true_tool(truth, q, declared=False)
        T_truth = poses(truth[f"{name}_true_poses"])
        np.testing.assert_allclose(T_truth, T, rtol=0, atol=2e-12)
        if name == "identification":     # 2400 position and 2400 rotation residuals
            assert_normal(cells(rows, tool_columns(family)[:3]) - T[:, :3, 3], SIGMA)
            assert_normal(rotation_residuals(T[:, :3, :3], cells(rows, tool_columns(family)[3:])), SIGMA_ROT)


def test_position_only_and_one_file_with_its_truth(family, tmp_path, capsys):
    out = ok(capsys, "simulate", *family.robot, "--poses", 8, "--noise", "none", "--position-only", "--seed", 1,
             "--out", tmp_path / "one.csv", "--truth", tmp_path / "t.json")
    assert "8 identification poses of" in out and "validation" not in out
    rows = rows_of(tmp_path / "one.csv")
    q = family.readings(rows)
    assert len(rows) == 8 and list(rows[0])[-3:] == tool_columns(family, position_only=True)
    assert len(rows[0]) == q.shape[1] + 3                       # no orientation columns
    truth = json.loads((tmp_path / "t.json").read_text())
    assert truth["position_only"] is True and truth["noise"] is None and "validation_true_poses" not in truth
    T = family.true_tool(truth, q, declared=False)
    # noise none: the written positions are the true ones
    np.testing.assert_allclose(cells(rows, tool_columns(family, True)), T[:, :3, 3], rtol=0, atol=2e-12)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.csv", "t.json"]


# ----------------------------------------------------------------------------- measured targets
@pytest.fixture(scope="module")
def with_targets(family, tmp_path_factory):
    d = tmp_path_factory.mktemp(f"targets_{family.name}")
    (d / "t.yaml").write_text(YAML)
    rc = main([str(a) for a in ["simulate", *family.robot, "--targets", d / "t.yaml", "--missing", "0.3",
                                "--poses", 300, "--validation-poses", 10, "--noise", f"{SIGMA!r},{SIGMA_ROT!r}",
                                "--seed", 6, "--out", d / "sim"]])
    assert rc == 0
    return d


def test_targets_truth_noise_and_missing_fraction(family, with_targets):
    d = with_targets
    truth = json.loads((d / "sim" / "truth.json").read_text())
    rows = rows_of(d / "sim" / "identification.csv")
    cols = ["x1", "y1", "z1", "x2", "y2", "z2", "qx2", "qy2", "qz2", "qw2", "x4", "y4", "z4"]
    assert list(rows[0])[-13:] == cols and len(rows) == 300
    assert [(t["name"], t["kind"], t["column"], t["known"]) for t in truth["targets"]] == \
        [("target1", "point", 1, False), ("target2", "frame", 2, False), ("target4", "point", 4, False)]
    # true placements: the YAML's with errors within 0.5 mm / 0.1 deg (points: no rotation)
    P_nom = poses([t["placement"] for t in truth["targets"]])
    P_true = poses([t["true_placement"] for t in truth["targets"]])
    np.testing.assert_allclose(P_nom[:, :3, 3], [[0.06, 0.0, 0.02], [-0.03, 0.07, 0.01], [0.0, -0.05, 0.05]],
                               rtol=0, atol=1e-15)
    dp = np.abs(P_true[:, :3, 3] - P_nom[:, :3, 3])
    assert np.all(dp <= 0.5e-3 * math.sqrt(3)) and dp.max() > 1e-5
    ang = (Rotation.from_matrix(P_nom[:, :3, :3]).inv() * Rotation.from_matrix(P_true[:, :3, :3])).magnitude()
    assert ang[0] == ang[2] == 0 and 0 < ang[1] <= math.radians(0.1) * math.sqrt(3)
    # the true target poses: the (independent) true tool poses times the true placements
    q = family.readings(rows)
    T = family.true_tool(truth, q, declared=True)
    np.testing.assert_allclose(poses([p for p in truth["identification_true_poses"]]), T, rtol=0, atol=2e-12)
    X = T[:, None] @ P_true[None]
    np.testing.assert_allclose(np.array([[p["xyz"] for p in row] for row in truth["identification_true_targets"]]),
                               X[:, :, :3, 3], rtol=0, atol=2e-12)
    # unseen: groups all or nothing, every row sees one, the fraction as asked
    p = cells(rows, cols[:3] + cols[3:6] + cols[10:]).reshape(300, 3, 3)
    quat = cells(rows, cols[6:10])
    seen = np.isfinite(p).all(axis=2)
    assert np.array_equal(seen, np.isfinite(p).any(axis=2)) and seen.any(axis=1).all()
    assert np.array_equal(np.isfinite(quat).all(axis=1), seen[:, 1]) and truth["missing"] == 0.3
    m, K = 0.3, 3
    expected = m - m ** K / K
    assert abs((1 - seen.mean()) - expected) < 4.5 * math.sqrt(expected * (1 - expected) / seen.size)
    # the noise of the seen readings: positions of every target, rotations of the frame target2
    assert_normal(p[seen] - X[:, :, :3, 3][seen], SIGMA)
    assert_normal(rotation_residuals(X[seen[:, 1], 1, :3, :3], quat[seen[:, 1]]), SIGMA_ROT)


def test_targets_are_calibrated_back(family, with_targets, capsys):
    """``calibrate --targets`` on the simulated markers, ``predict`` held out: at the noise level."""
    d = with_targets
    ok(capsys, "calibrate", d / "sim" / "identification.csv", *family.robot, "--targets", d / "t.yaml",
       "--noise", f"{SIGMA!r},{SIGMA_ROT!r}", *(["--prior", "none"] if family.name == "serial" else []),
       "--out", d / "cal.json")
    ok(capsys, "predict", d / "sim" / "validation.csv", "--calibration", d / "cal.json", "--out", d / "pred.csv")
    truth = json.loads((d / "sim" / "truth.json").read_text())
    true_va = np.array([[p["xyz"] for p in row] for row in truth["validation_true_targets"]])
    pred = cells(rows_of(d / "pred.csv"), [f"{c}{k}" for k in (1, 2, 4) for c in "xyz"]).reshape(10, 3, 3)
    rms = np.sqrt(np.mean(np.sum((pred - true_va) ** 2, axis=2)))
    assert rms < 2 * SIGMA, rms           # 300 poses of 3 markers: well below one reading's 3-D noise (35 um)


# ----------------------------------------------------------------------------- seeds, outputs, options
def test_same_seed_same_files_other_seed_other_files(family, tmp_path, capsys):
    (tmp_path / "t.yaml").write_text(YAML)
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        ok(capsys, "simulate", *family.robot, "--poses", 12, "--validation-poses", 4, "--seed", seed,
           "--targets", tmp_path / "t.yaml", "--missing", "0.2", "--out", tmp_path / name)
    for f in ("identification.csv", "validation.csv", "truth.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
        assert (tmp_path / "a" / f).read_bytes() != (tmp_path / "c" / f).read_bytes()


def test_outputs_checked_before_any_work(family, tmp_path, capsys):
    d = tmp_path / "sim"
    d.mkdir()
    (d / "validation.csv").write_text("keep\n")
    rc, _, err = run(capsys, "simulate", *family.robot, "--poses", 5, "--out", d)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "already exists" in err
    assert sorted(p.name for p in d.iterdir()) == ["validation.csv"] and (d / "validation.csv").read_text() == "keep\n"
    (tmp_path / "file").write_text("keep\n")
    for extra, needle in ((["--out", tmp_path / "file"], "is not a directory"),
                          (["--out", tmp_path / "s.csv", "--truth", tmp_path / "s.csv"], "the same file"),
                          (["--out", tmp_path / "s.csv", "--truth", tmp_path / "file"], "already exists")):
        rc, _, err = run(capsys, "simulate", *family.robot, "--poses", 5, *extra)
        assert rc == 2 and len(err.strip().splitlines()) == 1 and needle in err, (extra, err)
    assert not (tmp_path / "s.csv").exists() and (tmp_path / "file").read_text() == "keep\n"


def test_bad_options_are_one_line_and_write_nothing(family, tmp_path, capsys):
    (tmp_path / "t.yaml").write_text(YAML)
    y = tmp_path / "t.yaml"
    cases = [
        (["--targets", y, "--missing", "0.95"], "--missing 0.95"),
        (["--targets", y, "--missing", "-0.1"], "--missing -0.1"),
        (["--targets", y, "--missing", "nan"], "--missing nan"),
        (["--targets", y, "--missing", "lots"], "--missing"),
        (["--missing", "0.2"], "--missing: only with --targets"),
        (["--targets", y, "--position-only"], "--position-only"),
        (["--targets", tmp_path / "none.yaml"], "cannot read the targets file"),
        (["--truth", tmp_path / "t.json"], "--truth: only with --out FILE.csv"),
        (["--noise", "abc"], "--noise"),
        (["--noise", "-1e-5"], "--noise"),
        (["--poses", "0"], "--poses"),
    ]
    for extra, needle in cases:
        rc, _, err = run(capsys, "simulate", *family.robot, "--poses", "5", "--out", tmp_path / "x", *extra)
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and needle in lines[0], (extra, err)
    rc, _, err = run(capsys, "simulate", *family.robot, "--out", tmp_path / "x.csv", "--validation-poses", "3")
    assert rc == 2 and "--validation-poses: only with --out DIRECTORY" in err
    assert not (tmp_path / "x").exists() and not (tmp_path / "x.csv").exists()


def test_loaded_true_poses_are_linear_elastic(family):
    """The loaded-pose hook (issue 25): no wrench is the unloaded pose exactly; a small wrench moves
    the tool linearly (twice the wrench, twice the deflection, to 1 % at 20 N / 2 N m), and a softer
    robot (every s = 1) deflects more; a serial robot's joint springs c = c0 (1 + s) exactly double."""
    from iwr_calib.family.protocol import SimulateOptions
    from iwr_calib.family.registry import resolve

    fam = resolve(family.robot[1] if family.robot else None)
    rob = fam.load_robot(family.robot[1] if family.robot else None)
    opts = SimulateOptions()
    opts.model = fam.simulation_model(rob, opts)
    rng = np.random.default_rng(0)
    truth = fam.true_robot(rob, opts, rng)
    q, tool = fam.sample_readings(rob, truth, 3, rng)
    unloaded = fam.true_poses(rob, truth, q, tool=tool)
    np.testing.assert_array_equal(fam.true_poses(rob, truth, q, tool=tool, wrench=None).tool, unloaded.tool)
    W = np.tile([20.0, -10.0, 15.0, 2.0, -1.0, 1.5], (3, 1))
    n_joints = q.shape[1]

    def deflection(wrench, s):
        T = fam.true_poses(rob, truth, q, tool=tool, wrench=wrench, stiffness=np.full(n_joints, s)).tool
        return T[:, :3, 3] - unloaded.tool[:, :3, 3]

    d1, d2, soft = deflection(W, 0.0), deflection(2 * W, 0.0), deflection(W, 1.0)
    size = np.linalg.norm(d1, axis=1)
    assert np.all(size > 1e-7)
    assert np.all(np.linalg.norm(d2 - 2 * d1, axis=1) < 0.01 * size)
    assert np.all(np.linalg.norm(soft, axis=1) > 1.05 * size)
    if family.name == "serial":
        assert np.all(np.linalg.norm(soft - 2 * d1, axis=1) < 0.01 * size)


# ----------------------------------------------------------------------------- one job, the library's numbers
def test_the_job_gives_the_library_experiments(family, tmp_path):
    from iwr_calib.jobs.simulate import simulate_files

    sim = simulate_files(tmp_path / "sim", robot=family.robot[1] if family.robot else None, n_identification=10,
                         n_validation=5, seed=9, noise="1e-5,2e-5")
    rows = rows_of(sim.files[0]) + rows_of(sim.files[1])
    from iwr_calib.measure.dataset import Noise

    noise = Noise(position=1e-5, rotation=2e-5, leg=1e-5)
    if family.name == "iwr":
        from iwr_calib.iwr.simulation import simulate, write_dataset
        from iwr_calib.model.robot import load_robot

        ex = simulate(load_robot("iwr"), n_identification=10, n_validation=5, seed=9, noise=noise)
        write_dataset(tmp_path / "lib_id.csv", ex.identification)
        write_dataset(tmp_path / "lib_va.csv", ex.validation)
        assert (tmp_path / "lib_id.csv").read_bytes() == sim.files[0].read_bytes()
        assert (tmp_path / "lib_va.csv").read_bytes() == sim.files[1].read_bytes()
        return
    from iwr_calib.serial.simulate import simulate_serial

    ex = simulate_serial(family.rob, n_identification=10, n_validation=5, noise=noise, seed=9)
    T = np.concatenate([ex.T_id, ex.T_va])
    np.testing.assert_array_equal(family.readings(rows), np.concatenate([ex.q_id, ex.q_va]))
    np.testing.assert_array_equal(cells(rows, ["x1", "y1", "z1"]), T[:, :3, 3])
    from iwr_calib.model.se3 import matrix_to_quat

    np.testing.assert_array_equal(cells(rows, ["qx1", "qy1", "qz1", "qw1"]), matrix_to_quat(T[:, :3, :3]))
    np.testing.assert_allclose(np.array([p["value"] for p in json.loads(sim.files[2].read_text())["parameters"]]),
                               ex.theta_true, rtol=0, atol=0)


def test_old_module_name_is_the_moved_module():
    import iwr_calib.iwr.simulation as new
    import iwr_calib.measure.observation as shared
    import iwr_calib.measure.simulate as old
    from iwr_calib import simulate as flat
    from iwr_calib.measure.simulate import Experiment, add_noise, simulate, true_errors, truth_dict, write_dataset

    assert old is new and flat is new
    assert (Experiment, simulate, true_errors, truth_dict, write_dataset) == \
        (new.Experiment, new.simulate, new.true_errors, new.truth_dict, new.write_dataset)
    assert add_noise is shared.add_noise


# ----------------------------------------------------------------------------- the IWR's own
def test_iwr_leg_noise_and_error_tolerances(tmp_path, capsys):
    """SIGMA,SIGMA_ROT,SIGMA_LEG perturbs the leg readings (against the inverse kinematics of the true
    geometry at the true poses); random errors lie within the documented tolerances."""
    from iwr_calib.model import kinematics as K
    from iwr_calib.model.robot import load_robot_from_dict

    ok(capsys, "simulate", "--poses", 100, "--validation-poses", 1, "--noise", "1e-6,1e-6,5e-5", "--seed", 2,
       "--out", tmp_path / "s")
    truth = json.loads((tmp_path / "s" / "truth.json").read_text())
    assert truth["reading_noise_m"] == 5e-5
    rows = rows_of(tmp_path / "s" / "identification.csv")
    r = cells(rows, READ)
    g = load_robot_from_dict(truth["true_geometry"]).geometry
    legs_true = K.leg_lengths(g, r[:, :4], poses(truth["identification_true_poses"]))
    assert_normal(r[:, 4:] - legs_true, 5e-5)
    mm, deg = 1e-3, math.radians(1)
    for p in truth["parameters"]:      # presets.tolerances, written out (Publication 4)
        if p["kind"] == "point":
            tol = 0.1 * mm
        elif p["kind"] == "offset":
            tol = 0.5 * mm if p["unit"] == "m" else 0.1 * deg
        elif p["element"] == "base":
            tol = 1.0 * mm if p["axis"].startswith("t") else 0.1 * deg
        else:
            tol = 0.5 * mm if p["unit"] == "m" else 0.1 * deg
        assert abs(p["value"]) <= tol, p
    # the serial family has no legs
    pytest.importorskip("example_robot_data")
    rc, _, err = run(capsys, "simulate", "--robot", "ur5", "--noise", "1e-5,1e-5,1e-5", "--out", tmp_path / "u")
    assert rc == 2 and "no legs" in err and not (tmp_path / "u").exists()


def test_iwr_thesis_errors(tmp_path, capsys):
    from iwr_calib.calibrate import presets
    from iwr_calib.calibrate.errormodels import make_error_model
    from iwr_calib.model.robot import load_robot

    out = ok(capsys, "simulate", "--errors", "thesis", "--poses", 5, "--validation-poses", 1, "--out", tmp_path / "s")
    assert "model poe60, errors thesis" in out
    truth = json.loads((tmp_path / "s" / "truth.json").read_text())
    rob = load_robot("iwr")
    em = make_error_model("poe60", rob.geometry, rob.config)
    np.testing.assert_array_equal([p["value"] for p in truth["parameters"]], presets.thesis_errors(em))
    rc, _, err = run(capsys, "simulate", "--errors", "thesis", "--model", "full", "--out", tmp_path / "f")
    assert rc == 2 and "--errors thesis" in err and not (tmp_path / "f").exists()
    rc, _, err = run(capsys, "simulate", "--model", "offsets", "--out", tmp_path / "f")
    assert rc == 2 and "--model offsets: only for serial robots" in err
