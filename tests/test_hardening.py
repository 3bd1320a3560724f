"""Hardening (issue 16): special output files, directory names, one-line messages, the CAL.json schema,
streamed CSV reading with limits, out-of-memory, the reduced chi-square noise warning.

Each user mistake must be exit 2 with one line ``iwr-calib: error: ...`` naming the file (and the
field / row / column), and must destroy nothing.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import stat
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from iwr_calib import cli
from iwr_calib.calibrate.calfile import load_calibration
from iwr_calib.jobs.common import noise_mismatch
from iwr_calib.errors import ConfigError, InputError, OutputError
from iwr_calib.files import atomic_write_text, check_output_path
from iwr_calib.measure import csvio
from iwr_calib.measure.csvio import Measurements, read_measurements, write_measurements
from iwr_calib.iwr.simulation import simulate
from iwr_calib.model import se3
from iwr_calib.model.robot import load_robot
from iwr_calib.schema import POSE, ListOf, Number, Record, String, Vector, check


def call(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def one_error_line(rc, err) -> str:
    assert rc == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("iwr-calib: error: "), err
    return lines[0]


def write_dataset(path, d, noise_extra=None) -> Path:
    meas = Measurements(q=d.q, legs=d.legs, position=d.T_M_T[:, :3, 3], quat=se3.matrix_to_quat(d.T_M_T[:, :3, :3]))
    return write_measurements(path, meas, force=True)


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A small simulated experiment (noise 3e-6, the default stated noise) and its calibration."""
    d = tmp_path_factory.mktemp("harden")
    robot = load_robot("iwr")
    ex = simulate(robot, n_identification=14, n_validation=6, seed=11)
    ident = write_dataset(d / "ident.csv", ex.identification)
    valid = write_dataset(d / "valid.csv", ex.validation)
    rc, _, err = call("calibrate", ident, "--out", d / "cal.json")
    assert rc == 0, err
    return {"dir": d, "ident": ident, "valid": valid, "cal": d / "cal.json", "calibrate_stderr": err}


# ----------------------------------------------------------------------------- outputs
def test_fifo_output_refused_with_and_without_force(base, tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for force in ((), ("--force",)):
        rc, _, err = call("predict", base["valid"], "--calibration", base["cal"], "--out", fifo, *force)
        msg = one_error_line(rc, err)
        assert f"{fifo}: is a FIFO, not a regular file" in msg
        assert stat.S_ISFIFO(os.lstat(fifo).st_mode)  # still a FIFO


def test_device_behind_a_link_refused(tmp_path):
    """A symbolic link to /dev/null: a write would reach a character device (never replaced)."""
    link = tmp_path / "null.csv"
    link.symlink_to("/dev/null")
    for force in (False, True):
        with pytest.raises(OutputError, match="is a character device, not a regular file"):
            check_output_path(link, force=force)
        with pytest.raises(OutputError, match="character device"):
            atomic_write_text(link, "x\n", force=force)
    assert link.is_symlink() and stat.S_ISCHR(os.stat(link).st_mode)


def test_directory_and_trailing_slash_outputs(base, tmp_path):
    d = tmp_path / "adir"
    d.mkdir()
    rc, _, err = call("predict", base["valid"], "--calibration", base["cal"], "--out", d, "--force")
    assert "is a directory" in one_error_line(rc, err)
    assert d.is_dir()
    rc, _, err = call("calibrate", base["ident"], "--out", f"{tmp_path / 'newdir'}/")
    assert "names a directory" in one_error_line(rc, err)
    assert not (tmp_path / "newdir").exists()  # no regular file named newdir


def test_missing_parents_are_created_for_every_command(base, tmp_path):
    """One rule: missing parent directories of an output file are created (LM, predict, show alike)."""
    p = tmp_path / "a" / "b" / "pred.csv"
    rc, _, err = call("predict", base["valid"], "--calibration", base["cal"], "--out", p)
    assert rc == 0, err
    assert read_measurements(p, require_legs=False).n == 6
    c = tmp_path / "c" / "d" / "cal.json"
    rc, _, err = call("calibrate", base["ident"], "--out", c)
    assert rc == 0, err
    assert json.loads(c.read_text())["format"] == "iwr-calib/calibration"


def test_parent_that_is_a_file_refused_before_computing(base, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("keep\n")
    rc, _, err = call("calibrate", base["ident"], "--out", blocker / "cal.json")
    assert "is not a directory" in one_error_line(rc, err)
    assert blocker.read_text() == "keep\n"


def test_newline_in_file_name_keeps_row_and_column(tmp_path, base):
    bad = tmp_path / "bad\nfile.csv"
    lines = base["valid"].read_text().splitlines()
    cells = lines[2].split(",")
    cells[0] = "abc"
    lines[2] = ",".join(cells)
    bad.write_text("\n".join(lines) + "\n")
    rc, _, err = call("predict", bad, "--calibration", base["cal"], "--out", tmp_path / "p.csv")
    msg = one_error_line(rc, err)
    assert msg.endswith("bad\\nfile.csv: row 2, column q1: 'abc' is not a number"), msg


# ----------------------------------------------------------------------------- CAL.json schema
@pytest.mark.parametrize("key, value, field", [
    ("parameters", "oops", "parameters: expected a list"),
    ("outliers", "oops", "outliers: expected a list"),
    ("outliers", [{"row": "x"}], "outliers[0].row: expected an integer"),
    ("history", {"a": 1}, "history: expected a list"),
    ("history", [1, 2], "history[0]: expected a mapping"),
    ("fit", "oops", "fit: expected a mapping"),
    ("fit", {"reduced_chi2": "big"}, "fit.reduced_chi2: expected a finite number"),
    ("noise", [1, 2], "noise: expected a mapping"),
    ("noise", {"leg_m": -1.0}, "noise.leg_m: -1 m is below the minimum 0 m"),
    ("base", "oops", "base: expected a mapping"),
    ("base", {"xyz": [0, 0], "quat": [0, 0, 0, 1]}, "base.xyz: expected a list of 3 finite numbers (m)"),
    ("base", {"xyz": [0, 0, 0], "quat": [0, 0, 0, 2]}, "base.quat: norm 2 is not 1"),
    ("posterior", "oops", "posterior: expected a mapping"),
])
def test_report_refuses_wrong_types(base, tmp_path, key, value, field):
    d = json.loads(base["cal"].read_text())
    d[key] = value
    p = tmp_path / "c.json"
    p.write_text(json.dumps(d))
    rc, _, err = call("report", p, "--out", tmp_path / "rep")
    msg = one_error_line(rc, err)
    assert msg == f"iwr-calib: error: {p}: {field}" or msg.startswith(f"iwr-calib: error: {p}: {field}"), msg
    assert not (tmp_path / "rep").exists()


def test_parameter_value_not_finite(base, tmp_path):
    text = base["cal"].read_text()
    d = json.loads(text)
    d["parameters"][3]["value"] = float("nan")
    p = tmp_path / "c.json"
    p.write_text(json.dumps(d))  # NaN, as Python's json writes it
    with pytest.raises(ConfigError, match=r"parameters\[3\]\.value: expected a finite number, got nan"):
        load_calibration(p)
    assert load_calibration(base["cal"]).data == json.loads(text)  # the valid file loads unchanged


def test_schema_specs():
    spec = Record(required={"p": POSE, "names": ListOf(String())}, optional={"v": Vector(2, Number(unit="rad"))})
    good = {"p": {"xyz": [1.0, 2.0, 3.0], "quat": [0.0, 0.0, math.sin(0.1), math.cos(0.1)]}, "names": ["a"]}
    assert check(spec, good, "f.json") is good
    cases = [
        ({**good, "names": ["a", 3]}, "f.json: names[1]: expected a string, got 3"),
        ({**good, "v": [1.0, float("inf")]}, "f.json: v[1]: expected a finite number (rad), got inf"),
        ({**good, "v": [1.0, True]}, "f.json: v[1]: expected a finite number (rad), got True"),
        ({"names": []}, "f.json: (top level): the field 'p' is missing"),
        ({**good, "p": {"xyz": [1.0, 2.0, 3000.0], "quat": [0, 0, 0, 1]}}, "f.json: p.xyz[2]: 3000 m is not plausible"),
    ]
    for doc, message in cases:
        with pytest.raises(ConfigError) as info:
            check(spec, doc, "f.json")
        assert str(info.value).startswith(message), str(info.value)


def test_solidworks_data_without_set_column(tmp_path):
    from iwr_calib.thesis.solidworks import DATA_PATH

    rows = Path(DATA_PATH).read_text().splitlines()
    header = rows[0].split(",")
    j = header.index("set")
    p = tmp_path / "noset.csv"
    p.write_text("\n".join(",".join(c for k, c in enumerate(r.split(",")) if k != j) for r in rows) + "\n")
    rc, _, err = call("solidworks", "--data", p, "--out", tmp_path / "sw")
    assert "column set is missing" in one_error_line(rc, err)
    assert not (tmp_path / "sw").exists()


# ----------------------------------------------------------------------------- CSV reading
def _random_file(path: Path, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.3, 0.5, (n, 13))
    names = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6", "x", "y", "z"]
    with open(path, "w") as fh:
        fh.write(" ; ".join(names) + " ; pose\n")
        for i, r in enumerate(a):
            fh.write(" ; ".join(repr(float(x)) if i % 3 else f" {x:.17g} " for x in r) + f";{i}\n")
    return a


def test_streamed_reader_matches_numpy_and_stays_within_2x(tmp_path):
    p = tmp_path / "d.csv"
    _random_file(p, 20000)
    ref = np.loadtxt(p, delimiter=";", skiprows=1)  # an independent parser
    tracemalloc.start()
    try:
        m = read_measurements(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert np.array_equal(np.column_stack([m.q, m.legs, m.position]), ref[:, :13])
    assert np.array_equal(m.extra["pose"], np.arange(20000))
    assert m.sha256 == __import__("hashlib").sha256(p.read_bytes()).hexdigest()
    assert peak < 2.0 * p.stat().st_size, (peak, p.stat().st_size)


def test_size_and_row_limits(tmp_path):
    p = tmp_path / "d.csv"
    _random_file(p, 50)
    with pytest.raises(InputError, match=r"^.*d\.csv: more than 10 data rows, the limit for a measurement file"):
        read_measurements(p, max_rows=10)
    assert read_measurements(p, max_rows=50).n == 50
    with pytest.raises(InputError, match=r"d\.csv: 0 MiB is larger than 0 MiB, the limit"):
        read_measurements(p, max_bytes=100)
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:  # a sparse 600 MiB file: refused by its size, before reading
        fh.write(b"q1,q2,q3,q4,l1,l2,l3,l4,l5,l6\n")
        fh.truncate(600 * 2**20)
    rc, _, err = call("calibrate", big, "--out", tmp_path / "cal.json")
    assert "600 MiB is larger than 512 MiB, the limit for a measurement file" in one_error_line(rc, err)
    assert csvio.MAX_BYTES == 512 * 2**20


def test_unbounded_stream_stops_at_the_limit():
    with pytest.raises(InputError, match="/dev/zero: more than 1 MiB of data"):
        read_measurements("/dev/zero", max_bytes=2**20)


def test_out_of_memory_is_one_line(base, tmp_path, monkeypatch):
    from iwr_calib.measure import load as load_module

    def boom(*args, **kwargs):
        raise MemoryError()

    monkeypatch.setattr(load_module, "read_measurements", boom)
    rc, _, err = call("calibrate", base["ident"], "--out", tmp_path / "cal.json")
    assert "out of memory" in one_error_line(rc, err)
    assert not (tmp_path / "cal.json").exists()


# ----------------------------------------------------------------------------- noise warning
def test_noise_mismatch_thresholds():
    assert noise_mismatch({"chi2": 8.9 * 100, "dof": 100}) is None  # 2.98x: inside the factor 3
    hi = noise_mismatch({"chi2": 908.0 * 306, "dof": 306})
    assert hi and "reduced chi-square 908" in hi and f"{math.sqrt(908):.3g}x" in hi and "too small" in hi
    lo = noise_mismatch({"chi2": 0.01 * 50, "dof": 50})
    assert lo and "0.1x the stated noise" in lo and "10x too large" in lo
    assert noise_mismatch({"chi2": None, "dof": 5}) is None


def test_calibrate_warns_when_stated_noise_is_30x_off(base, tmp_path):
    assert "warning" not in base["calibrate_stderr"]  # the right noise: no warning
    rc, _, err = call("calibrate", base["ident"], "--out", tmp_path / "c.json", "--noise", "1e-7")
    assert rc == 0, err
    warnings = [ln for ln in err.splitlines() if ln.startswith("iwr-calib: warning: ")]
    assert len(warnings) == 1 and "reduced chi-square" in warnings[0] and "too small" in warnings[0], err
    red = json.loads((tmp_path / "c.json").read_text())["fit"]["reduced_chi2"]
    assert red > 9 and f"{red:.4g}" in warnings[0]


def test_calibrated_file_passes_its_own_schema(base):
    cal = load_calibration(base["cal"])
    d = copy.deepcopy(cal.data)
    assert d["fit"]["n_used"] == 14


# ----------------------------------------------------------------------------- start-up
def test_compiled_kernel_one_signature_and_equal_to_numpy():
    """The numba kernel: one compiled signature for read-only and writable inputs, same numbers as numpy."""
    from iwr_calib.model import fastkin
    from iwr_calib.model import kinematics as K

    robot = load_robot("iwr")
    ex = simulate(robot, n_identification=12, n_validation=1, noise=None, seed=5)
    d = ex.identification
    g = robot.geometry
    q_ro = d.q.copy()
    q_ro.setflags(write=False)
    ref = K.leg_lengths(g, d.q, d.T_M_T)
    a = fastkin.leg_lengths_population(g, q_ro, d.T_M_T, engine="numba")
    b = fastkin.leg_lengths_population(g, d.q.copy(), np.array(d.T_M_T), engine="numba")
    assert np.max(np.abs(a - ref)) < 1e-14 and np.max(np.abs(b - ref)) < 1e-14
    from iwr_calib.model._legs_kernel import _legs_kernel

    assert len(_legs_kernel.signatures) == 1, _legs_kernel.signatures
    # small calls stay in numpy (numba is not worth importing for a 60-pose LM fit)
    assert 12 < fastkin.MIN_COMPILED_WORK
    with pytest.raises(ValueError, match="engine"):
        fastkin.leg_lengths_population(g, d.q, d.T_M_T, engine="fortran")


_BLAS_ORDERS = ["import iwr_calib; import numpy; import scipy.linalg",
                "import numpy; import iwr_calib; import scipy.linalg",
                "import numpy, scipy.linalg; import iwr_calib",
                "import scipy.optimize; import iwr_calib.cli"]


@pytest.mark.parametrize("user", [None, "2"])
def test_blas_threads_limited_whatever_the_import_order(user):
    """Every BLAS loaded (numpy's and scipy's OpenBLAS) runs 1 thread in any import order; a
    user's own OMP_NUM_THREADS is kept, also in any order.  (Without the guard OpenBLAS starts
    one thread per CPU: on a 1-CPU machine the first case cannot fail.)"""
    import subprocess
    import sys

    code = ("; from threadpoolctl import threadpool_info; "
            "print(sorted({i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'}), "
            "len([i for i in threadpool_info() if i['user_api'] == 'blas']))")
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                                            "MKL_NUM_THREADS")}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parents[1])
    if user is not None:
        env["OMP_NUM_THREADS"] = user
    for order in _BLAS_ORDERS:
        out = subprocess.run([sys.executable, "-c", order + code], capture_output=True, text=True, env=env,
                             check=True)
        threads, libraries = out.stdout.split("] ")
        assert threads + "]" == f"[{user or 1}]" and int(libraries) >= 2, (order, out.stdout + out.stderr)


def test_urdf_cache_returns_the_xacro_expansion(tmp_path, monkeypatch):
    from iwr_calib.model import robot as R
    from iwr_calib.model.urdf_cache import cache_dir

    monkeypatch.setenv("IWR_CALIB_CACHE_DIR", str(tmp_path / "cache"))
    assert cache_dir() == tmp_path / "cache"
    path = R.resolve_config("iwr")
    fresh = R._expand_xacro_cached(str(path), path.stat().st_mtime)  # xacro itself
    first = R.expand_urdf("iwr")
    entries = list((tmp_path / "cache").glob("urdf-*.txt"))
    assert first == fresh and len(entries) == 1
    entries[0].write_text(fresh + "<!-- from the cache -->")  # the second call reads the entry
    assert R.expand_urdf("iwr").endswith("<!-- from the cache -->")
    cfg = tmp_path / "mine.yaml"
    cfg.write_text(path.read_text())  # another config file: another key
    R.expand_urdf(str(cfg))
    assert len(list((tmp_path / "cache").glob("urdf-*.txt"))) == 2
    monkeypatch.setenv("IWR_CALIB_CACHE_DIR", "off")
    assert cache_dir() is None and R.expand_urdf("iwr") == fresh


def test_calibrate_start_up_imports_only_what_it_uses(tmp_path):
    """A small hybrid calibrate never imports numba (below fastkin.MIN_COMPILED_WORK), the serial
    family's modules or matplotlib; the package and the CLI parser alone import no scipy."""
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    code = ("import sys; import iwr_calib.cli; from iwr_calib.cli.app import build_parser; build_parser(); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'numba', 'matplotlib')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
    from iwr_calib.iwr import simulation as S
    from iwr_calib.model.robot import load_robot

    ex = S.simulate(load_robot("iwr"), n_identification=15, n_validation=1, seed=3)
    S.write_dataset(tmp_path / "d.csv", ex.identification)
    code = ("import sys; from iwr_calib.cli import main; rc = main(sys.argv[1:]); "
            "print(rc, sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'matplotlib'}), "
            "sorted(m for m in sys.modules if m.startswith('iwr_calib.serial.')))")
    out = subprocess.run([sys.executable, "-c", code, "calibrate", str(tmp_path / "d.csv"), "--out",
                          str(tmp_path / "cal.json")], capture_output=True, text=True, env=env, check=True)
    # the registry resolves the IWR without importing another family's code
    assert out.stdout.strip().splitlines()[-1] == "0 [] []", out.stdout + out.stderr


@pytest.mark.parametrize("command", ["validate", "predict", "report", "export"])
def test_empty_calibration_path_is_a_mistake(base, tmp_path, command):
    """``--calibration ''`` is not "no calibration" (issue 16: validate ignored it and exited 0);
    ``report ''`` was an internal error (exit 1)."""
    argv = {"validate": ["validate", base["valid"], "--calibration", ""],
            "predict": ["predict", base["valid"], "--calibration", "", "--out", tmp_path / "p.csv"],
            "report": ["report", "", "--out", tmp_path / "r"],
            "export": ["export", "", "--out", tmp_path / "x.urdf"]}[command]
    rc, out, err = call(*argv)
    line = one_error_line(rc, err)
    assert line.endswith("calibration: empty path"), line
    assert not list(tmp_path.iterdir())


# ----------------------------------------------------------------------------- issue 27: CAL.json nesting, BOM
def _cal_commands(base, cal, tmp_path):
    return {"predict": ["predict", base["valid"], "--calibration", cal, "--out", tmp_path / "o" / "p.csv"],
            "validate": ["validate", base["valid"], "--calibration", cal],
            "export": ["export", cal, "--out", tmp_path / "o"],
            "report": ["report", cal, "--out", tmp_path / "o"]}


@pytest.mark.parametrize("shape", ["array", "in_a_field"])
@pytest.mark.parametrize("command", ["predict", "validate", "export", "report"])
def test_deeply_nested_calibration_refused(base, tmp_path, command, shape):
    """A CAL.json nested 100 000 deep was an internal RecursionError (exit 1), and one nested 500 deep
    inside a field passed the parser: both are one line naming the file."""
    cal = tmp_path / "deep.json"
    if shape == "array":
        cal.write_text("[" * 100_000 + "]" * 100_000)
    else:
        d = json.loads(base["cal"].read_text())
        d["fit"]["extra"] = json.loads("[" * 500 + "]" * 500)
        cal.write_text(json.dumps(d))
    rc, _, err = call(*_cal_commands(base, cal, tmp_path)[command])
    line = one_error_line(rc, err)
    assert str(cal) in line and "nested" in line, line
    assert not (tmp_path / "o").exists()


def test_calibration_with_a_bom_is_read(base, tmp_path):
    """A CAL.json saved with a UTF-8 byte-order mark (as CSV and YAML files may be): the same predictions."""
    cal = tmp_path / "bom.json"
    cal.write_bytes(b"\xef\xbb\xbf" + base["cal"].read_bytes())
    for c, name in ((base["cal"], "plain.csv"), (cal, "bom.csv")):
        rc, _, err = call("predict", base["valid"], "--calibration", c, "--out", tmp_path / name)
        assert rc == 0, err
    assert (tmp_path / "bom.csv").read_text() == (tmp_path / "plain.csv").read_text()
    rc, out, err = call("validate", base["valid"], "--calibration", cal)
    assert rc == 0, err
    rc, _, err = call("report", cal, "--out", tmp_path / "rep")
    assert rc == 0, err


# ----------------------------------------------------------------------------- issue 27 O, R
@pytest.mark.parametrize("name", ["iwr", "thesis_dh"])
def test_show_default_readings_valid_for_every_builtin_robot(tmp_path, name):
    """``show --robot thesis_dh`` refused its own home ("l2 = 0.349998 m is outside its range": the
    thesis' rounded coordinates give legs 2 um short): the default readings lie in the ranges, within
    a few um of the geometric home, and their tool pose is the forward kinematics of them."""
    from iwr_calib.model import kinematics as K
    from iwr_calib.model.config import builtin_configs
    from iwr_calib.iwr.show import check_ranges, default_readings

    assert name in builtin_configs()
    robot = load_robot(name)
    q = default_readings(robot)
    check_ranges(q, robot.ranges)                                 # no slack needed
    for n, v in zip(["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"], q):
        lo, hi = robot.ranges[n]
        assert lo <= v <= hi, (n, v)
    np.testing.assert_allclose(q, robot.home_readings(), rtol=0, atol=1e-5)
    out = tmp_path / "robot.html"
    rc, text, err = call("show", "--robot", name, "--out", out)
    assert rc == 0, err
    assert out.is_file()
    fk = K.tool_poses(robot.geometry, q[None, :4], q[None, 4:], raise_on_failure=False)
    xyz = fk.T_M_T[0, :3, 3]
    assert f"xyz [{xyz[0]:.6f}, {xyz[1]:.6f}, {xyz[2]:.6f}] m" in text
    assert sorted(builtin_configs()) == ["iwr", "thesis_dh"], "a new built-in robot: add it above"


def test_noise_zero_means_noiseless_for_simulate_only(base, tmp_path):
    """docs/hardening.md said --noise "must be positive", but simulate accepts 0 (= none): the code is
    right (a zero component gives a noiseless part, --noise 0 is none), the docs say so now; a stated
    uncertainty (calibrate, identifiability, plan) must still be positive."""
    from iwr_calib.errors import UserError
    from iwr_calib.measure.dataset import parse_noise

    assert parse_noise("0") is None and parse_noise("0,0,0") is None
    n = parse_noise("0,1e-5")
    assert n.rotation == 1e-5 and n.position <= 1e-12
    with pytest.raises(UserError, match="must be positive"):
        parse_noise("0", allow_none=False)
    a, b = tmp_path / "a", tmp_path / "b"
    for out, noise in ((a, "0"), (b, "none")):
        rc, _, err = call("simulate", "--poses", 5, "--validation-poses", 2, "--seed", 4, "--noise", noise, "--out", out)
        assert rc == 0, err
    assert (a / "identification.csv").read_text() == (b / "identification.csv").read_text()
    rc, _, err = call("calibrate", a / "identification.csv", "--noise", "0", "--out", tmp_path / "c.json")
    assert "must be positive" in one_error_line(rc, err)
    doc = (Path(__file__).resolve().parents[1] / "docs" / "hardening.md").read_text()
    assert "must be positive and finite" not in doc
    assert "`simulate --noise 0` is `--noise none`" in doc
