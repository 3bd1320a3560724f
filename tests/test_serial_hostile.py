"""Hostile input for the serial robot commands (issue 13, last bullet; issue 16's contract).

Every case is a user mistake: a broken URDF, CSV, target YAML, calibration file or option.  Each
must end with exit status 2 and ONE line ``iwr-calib: error: ...`` on stderr that names the file
(and the row / column / field), no traceback, and nothing written or overwritten.

A three-joint URDF (``tiny``) keeps every case fast (milliseconds of Pinocchio).
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from iwr_calib import cli

JOINT = ('<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
         '<origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/>{limit}{extra}</joint>')
LIMIT = '<limit lower="{lo}" upper="{hi}" effort="1" velocity="1"/>'


def urdf(joints=None, name="tiny", extra_links=()) -> str:
    """A chain base_link -> l1 -> l2 -> l3 -> tool0; ``joints`` overrides fields of j1..j3."""
    spec = [dict(name="j1", kind="revolute", parent="base_link", child="l1", xyz="0 0 0.1", axis="0 0 1"),
            dict(name="j2", kind="revolute", parent="l1", child="l2", xyz="0 0 0.2", axis="0 1 0"),
            dict(name="j3", kind="revolute", parent="l2", child="l3", xyz="0.3 0 0", axis="0 1 0")]
    for k, over in (joints or {}).items():
        spec[k].update(over)
    body = []
    for j in spec:
        lim = j.pop("limit", LIMIT.format(lo=-2, hi=2))
        body.append(JOINT.format(limit=lim, extra=j.pop("extra", ""), **j))
    body.append('<joint name="t" type="fixed"><parent link="l3"/><child link="tool0"/>'
                '<origin xyz="0.1 0 0.05" rpy="0 0 0"/></joint>')
    links = "".join(f'<link name="{n}"/>' for n in ("base_link", "l1", "l2", "l3", "tool0", *extra_links))
    return f'<?xml version="1.0"?>\n<robot name="{name}">{links}{"".join(body)}</robot>\n'


def call(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main([str(a) for a in argv])
        except SystemExit as exc:
            rc = exc.code
    return rc, out.getvalue(), err.getvalue()


def ok(*argv) -> str:
    rc, out, err = call(*argv)
    assert rc == 0, err
    return out


SOURCE: dict[str, Path] = {}


@pytest.fixture(scope="module")
def w(tmp_path_factory):
    """The tiny robot, simulated identification / validation data, a calibration, readings, poses."""
    d = tmp_path_factory.mktemp("hostile")
    (d / "tiny.urdf").write_text(urdf())
    ok("simulate", "--robot", d / "tiny.urdf", "--poses", 24, "--validation-poses", 6, "--seed", 3,
       "--out", d / "sim")
    ok("calibrate", d / "sim" / "identification.csv", "--robot", d / "tiny.urdf", "--out", d / "cal.json")
    lines = (d / "sim" / "validation.csv").read_text().splitlines()
    (d / "q.csv").write_text("\n".join(",".join(r.split(",")[:3]) for r in lines) + "\n")
    SOURCE["csv"] = d / "sim" / "identification.csv"
    ok("predict", d / "q.csv", "--calibration", d / "cal.json", "--out", d / "pred.csv")
    pred = (d / "pred.csv").read_text().splitlines()
    head = pred[0].split(",")
    cols = [head.index(c) for c in ("tip_x", "tip_y", "tip_z", "tip_qx", "tip_qy", "tip_qz", "tip_qw")]
    poses = ["x,y,z,qx,qy,qz,qw"] + [",".join(r.split(",")[i] for i in cols) for r in pred[1:]]
    (d / "poses.csv").write_text("\n".join(poses) + "\n")
    return d


# ----------------------------------------------------------------------------- bad files
def _csv(d: Path, name: str, lines) -> Path:
    p = d / f"{name}.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


def bad_csv(d: Path, kind: str) -> Path:
    """A broken copy of the identification CSV (header j1,j2,j3,x1,y1,z1,qx1,qy1,qz1,qw1) in ``d``."""
    lines = SOURCE["csv"].read_text().splitlines()
    head, rows = lines[0], lines[1:]
    cells = [r.split(",") for r in rows]

    def with_cell(r, c, text):
        out = [list(x) for x in cells]
        out[r][c] = text
        return [head] + [",".join(x) for x in out]

    if kind == "missing_joint":
        return _csv(d, kind, [head.replace("j2", "jj2")] + rows)
    if kind == "duplicate_column":
        return _csv(d, kind, [head + ",j1"] + [r + "," + r.split(",")[0] for r in rows])
    if kind == "duplicate_target":
        return _csv(d, kind, [head + ",x"] + [r + ",0.1" for r in rows])
    if kind in ("nan_joint", "inf_joint", "text_joint"):
        return _csv(d, kind, with_cell(4, 1, {"nan_joint": "nan", "inf_joint": "inf", "text_joint": "abc"}[kind]))
    if kind == "nan_target":
        return _csv(d, kind, with_cell(4, 4, "NaN"))
    if kind == "huge_number":
        return _csv(d, kind, with_cell(4, 4, "1e400"))
    if kind == "degrees":
        return _csv(d, kind, [head] + [",".join([str(float(c) * 57.29578) for c in x[:3]] + x[3:]) for x in cells])
    if kind == "one_row":
        return _csv(d, kind, [head, rows[0]])
    if kind == "identical_rows":
        return _csv(d, kind, [head] + [rows[0]] * 20)
    if kind == "quat_not_unit":
        return _csv(d, kind, [head] + [",".join(x[:6] + [str(2 * float(c)) for c in x[6:]]) for x in cells])
    if kind == "quat_zero":
        return _csv(d, kind, [head] + [",".join(x[:6] + ["0"] * 4) if i == 3 else ",".join(x)
                                       for i, x in enumerate(cells)])
    if kind == "no_target_seen":
        return _csv(d, kind, [head] + [",".join(x[:3] + [""] * 7) for x in cells])
    if kind == "long_row":
        return _csv(d, kind, [head] + rows[:5] + [rows[5] + ",1"] + rows[6:])
    if kind == "header_only":
        return _csv(d, kind, [head])
    if kind == "empty":
        p = d / "empty.csv"
        p.write_text("")
        return p
    if kind == "binary":
        p = d / "binary.csv"
        p.write_bytes(b"\x00\xff\xfe garbage \x89PNG\r\n\x1a\n")
        return p
    if kind == "bad_quote":
        return _csv(d, kind, [head] + rows[:2] + ['"0.1,' + rows[2]] + rows[3:])
    raise KeyError(kind)


def bad_urdf(d: Path, kind: str) -> Path:
    """A broken robot description (``tiny`` with one defect)."""
    p = d / f"{kind}.urdf"
    if kind == "empty":
        text = ""
    elif kind == "garbage":
        text = "this is not xml at all\n"
    elif kind == "truncated":
        text = urdf()[:200]
    elif kind == "no_robot":
        text = '<?xml version="1.0"?>\n<nothing/>\n'
    elif kind == "fixed_only":
        text = urdf({0: dict(kind="fixed"), 1: dict(kind="fixed"), 2: dict(kind="fixed")})
    elif kind == "floating":
        text = urdf({0: dict(kind="floating")})
    elif kind == "planar":
        text = urdf({1: dict(kind="planar")})
    elif kind == "mimic":
        text = urdf({2: dict(extra='<mimic joint="j2" multiplier="1" offset="0"/>')})
    elif kind == "nan_limits":
        text = urdf({1: dict(limit=LIMIT.format(lo="nan", hi="nan"))})
    elif kind == "inf_limits":
        text = urdf({1: dict(limit=LIMIT.format(lo="-inf", hi="inf"))})
    elif kind == "nan_origin":
        text = urdf({1: dict(xyz="0 nan 0.2")})
    elif kind == "zero_axis":
        text = urdf({1: dict(axis="0 0 0")})
    elif kind == "duplicate_joint":
        text = urdf({2: dict(name="j2")})
    elif kind == "reserved_name":
        text = urdf({1: dict(name="base")})
    elif kind == "binary":
        p.write_bytes(b"\x00\xff\xfe\x89PNG\r\n")
        return p
    else:
        raise KeyError(kind)
    p.write_text(text)
    return p


#: (case id, bad URDF, needle beyond the file name)
URDF_CASES = [
    ("empty", "cannot read the URDF"),
    ("garbage", "cannot read the URDF"),
    ("truncated", "cannot read the URDF"),
    ("no_robot", "cannot read the URDF"),
    ("binary", "cannot read the URDF"),
    ("fixed_only", "not moved by any joint"),
    ("floating", "only 1-DOF"),
    ("planar", "only 1-DOF"),
    ("mimic", "mimic"),
    ("nan_limits", "<limit lower>"),
    ("inf_limits", "finite number"),
    ("nan_origin", "finite number"),
    ("zero_axis", "axis"),
    ("duplicate_joint", "j2"),
    ("reserved_name", "clashes"),
]


def assert_one_line(rc, err, *needles) -> str:
    assert rc == 2, err
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("iwr-calib: error: "), err
    for n in needles:
        if n is not None:
            assert str(n) in lines[0], (n, lines[0])
    return lines[0]


@pytest.mark.parametrize("kind,needle", URDF_CASES, ids=[c[0] for c in URDF_CASES])
def test_bad_urdf(w, tmp_path, kind, needle):
    robot = bad_urdf(tmp_path, kind)
    data = w / "sim" / "identification.csv"
    out = tmp_path / "out" / "cal.json"
    if needle is None:           # accepted: a valid calibration
        ok("calibrate", data, "--robot", robot, "--out", out)
        assert json.loads(out.read_text())["fit"]["n_used"] == 24
        return
    for argv in (["calibrate", data, "--robot", robot, "--out", out],
                 ["predict", w / "q.csv", "--robot", robot, "--out", out],
                 ["identifiability", data, "--robot", robot],
                 ["simulate", "--robot", robot, "--poses", 5, "--out", tmp_path / "out" / "sim.csv"]):
        rc, _, err = call(*argv)
        assert_one_line(rc, err, robot, needle)
        assert not (tmp_path / "out").exists(), argv


def test_urdf_directory_as_robot(w, tmp_path):
    d = tmp_path / "dir.urdf"
    d.mkdir()
    rc, _, err = call("calibrate", w / "sim" / "identification.csv", "--robot", d, "--out", tmp_path / "c.json")
    assert_one_line(rc, err, d)


CSV_CASES = [
    ("missing_joint", "missing joint column(s) j2"),
    ("duplicate_column", "column 'j1' appears twice"),
    ("duplicate_target", "target 1 is given twice"),
    ("nan_joint", "row 5, column j2"),
    ("inf_joint", "row 5, column j2"),
    ("text_joint", "row 5, column j2"),
    ("nan_target", "row 5, column y1"),
    ("huge_number", "row 5, column y1"),
    ("degrees", "column j"),
    ("one_row", "at least 3"),
    ("identical_rows", "poses"),
    ("quat_not_unit", "row 1, columns qx1,qy1,qz1,qw1"),
    ("quat_zero", "row 4, columns qx1,qy1,qz1,qw1: the quaternion is zero"),
    ("no_target_seen", "no target is seen"),
    ("long_row", "row 6: 11 cells"),
    ("header_only", "no data rows"),
    ("empty", "empty"),
    ("binary", None),
    ("bad_quote", "row"),
]


@pytest.mark.parametrize("kind,needle", CSV_CASES, ids=[c[0] for c in CSV_CASES])
def test_bad_csv_calibrate(w, tmp_path, kind, needle):
    data = bad_csv(tmp_path, kind)
    out = tmp_path / "out" / "cal.json"
    rc, _, err = call("calibrate", data, "--robot", w / "tiny.urdf", "--out", out)
    assert_one_line(rc, err, data, needle)
    assert not (tmp_path / "out").exists()


#: the reading checks apply to every command that reads joint readings
READING_CASES = ["missing_joint", "nan_joint", "text_joint", "degrees", "empty"]


@pytest.mark.parametrize("command", ["predict", "validate", "identifiability"])
@pytest.mark.parametrize("kind", READING_CASES)
def test_bad_csv_other_commands(w, tmp_path, command, kind):
    data = bad_csv(tmp_path, kind)
    out = tmp_path / "out" / "p.csv"
    argv = {"predict": ["predict", data, "--calibration", w / "cal.json", "--out", out],
            "validate": ["validate", data, "--calibration", w / "cal.json"],
            "identifiability": ["identifiability", data, "--robot", w / "tiny.urdf"]}[command]
    rc, _, err = call(*argv)
    assert_one_line(rc, err, data)
    assert not (tmp_path / "out").exists()


def test_degrees_given_as_radians_names_row_column_and_units(w, tmp_path):
    data = bad_csv(tmp_path, "degrees")
    rc, _, err = call("calibrate", data, "--robot", w / "tiny.urdf", "--out", tmp_path / "c.json")
    line = assert_one_line(rc, err, data, "outside the limits", "--units")
    assert "row " in line and "column j" in line


# ----------------------------------------------------------------------------- target YAML
TARGET_YAMLS = [
    ("not_yaml", "targets: [\n", "not valid YAML"),
    ("not_a_list", "targets: oops\n", "targets"),
    ("empty_list", "targets: []\n", "targets"),
    ("xyz_text", "targets:\n  - {name: target1, kind: frame, xyz: oops}\n", "targets[0]"),
    ("xyz_nan", "targets:\n  - {name: target1, kind: frame, xyz: [.nan, 0, 0]}\n", "targets[0]"),
    ("std_negative", "targets:\n  - {name: target1, kind: frame, std: [-1, 0.1]}\n", "targets[0]"),
    ("kind_wrong", "targets:\n  - {name: target1, kind: laser}\n", "targets[0]"),
    ("kind_mismatch", "targets:\n  - {name: target1, kind: point}\n", "is a point"),
    ("index_absent", "targets:\n  - {name: target7, kind: frame}\n", "x7,y7,z7"),
    ("index_text", "targets:\n  - {name: one, kind: frame}\n", "targets[0]"),
]


@pytest.mark.parametrize("name,text,needle", TARGET_YAMLS, ids=[c[0] for c in TARGET_YAMLS])
def test_bad_target_yaml(w, tmp_path, name, text, needle):
    y = tmp_path / "targets.yaml"
    y.write_text(text)
    out = tmp_path / "out" / "cal.json"
    rc, _, err = call("calibrate", w / "sim" / "identification.csv", "--robot", w / "tiny.urdf", "--targets", y,
                      "--out", out)
    assert_one_line(rc, err, y, needle)
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- CAL.json
BAD_VALUES = ["oops", 1.5, [], {}, None, True, [1, "a"]]
FIELDS = ["urdf", "tip", "joints", "joint_kinds", "q_locked", "model", "targets", "base_registered", "base",
          "parameters", "prior", "fit", "outliers", "noise", "identifiable", "version", "robot", "robot_name"]
OPTIONAL = {"model", "joint_kinds", "base", "prior", "fit", "outliers", "noise", "identifiable", "robot_name"}


def _mutated(w, tmp_path, field, value) -> Path:
    d = json.loads((w / "cal.json").read_text())
    d[field] = value
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    return p


@pytest.mark.parametrize("field", FIELDS)
def test_calibration_field_of_the_wrong_type(w, tmp_path, field):
    """Each field x each bad value: predict and validate either refuse it (exit 2, one line naming
    the file and the field) or, for an optional field, ignore it with the right numbers."""
    good = (w / "pred.csv").read_text()
    for value in BAD_VALUES:
        cal = _mutated(w, tmp_path, field, value)
        out = tmp_path / "out" / "p.csv"
        rc, _, err = call("predict", w / "q.csv", "--calibration", cal, "--out", out)
        if rc == 0 and field in OPTIONAL:
            assert out.read_text() == good, (field, value)
            out.unlink()
            continue
        assert_one_line(rc, err, cal, field)
        assert not out.exists()
        rc, _, err = call("validate", w / "sim" / "validation.csv", "--calibration", cal)
        assert rc == 0 and field in OPTIONAL or assert_one_line(rc, err, cal, field)


CAL_CASES = [
    ("joints_wrong_names", {"joints": ["j1", "j2", "jx"]}, "jx"),
    ("joints_empty", {"joints": []}, "joints"),
    ("joints_repeat", {"joints": ["j1", "j1", "j2"]}, "joints"),
    ("target_kind", {"targets": [{"name": "target1", "kind": "laser", "column": 1,
                                  "placement": {"xyz": [0, 0, 0], "quat": [0, 0, 0, 1]}}]}, "kind"),
    ("target_column", {"targets": [{"name": "target1", "kind": "frame", "column": "a",
                                    "placement": {"xyz": [0, 0, 0], "quat": [0, 0, 0, 1]}}]}, "column"),
    ("target_quat_zero", {"targets": [{"name": "target1", "kind": "frame", "column": 1,
                                       "placement": {"xyz": [0, 0, 0], "quat": [0, 0, 0, 0]}}]}, "quat"),
    ("targets_empty", {"targets": []}, "targets"),
    ("base_nan", {"base_registered": {"xyz": [float("nan"), 0, 0], "quat": [0, 0, 0, 1]}}, "base_registered"),
    ("urdf_missing_file", {"urdf": {"source": "/nonexistent/robot.urdf", "sha256": None}}, "does not exist"),
    ("urdf_source_number", {"urdf": {"source": 5}}, "urdf.source"),
    ("tip_unknown", {"tip": "nope"}, "nope"),
    ("q_locked_length", {"q_locked": [0.0]}, "q_locked"),
    ("model_unknown", {"model": "dh54"}, "model"),
    ("param_value_text", "value_text", "parameters"),
    ("param_value_nan", "value_nan", "parameters"),
    ("not_json", "not_json", "not a readable calibration file"),
    ("json_list", "json_list", None),
    ("hybrid_for_serial", "hybrid", None),
]


def _cal_case(w, tmp_path, change) -> Path:
    d = json.loads((w / "cal.json").read_text())
    p = tmp_path / "bad.json"
    if change == "not_json":
        p.write_text("{ not json")
        return p
    if change == "json_list":
        p.write_text("[1, 2]")
        return p
    if change == "hybrid":
        d["robot"] = "iwr"
    elif change == "value_text":
        d["parameters"][4]["value"] = "abc"
    elif change == "value_nan":
        d["parameters"][4]["value"] = float("nan")
    else:
        d.update(change)
    p.write_text(json.dumps(d))
    return p


def _calibration_command(w, tmp_path, command: str, cal) -> list:
    """The command line of ``command`` on the calibration file ``cal`` (outputs under ``tmp_path/out``)."""
    out = tmp_path / "out" / "o.csv"
    return {"predict": ["predict", w / "q.csv", "--calibration", cal, "--out", out],
            "validate": ["validate", w / "sim" / "validation.csv", "--calibration", cal],
            "export": ["export", cal, "--out", tmp_path / "out"],
            "report": ["report", cal, "--out", tmp_path / "out"],
            "compensate": ["compensate", w / "poses.csv", "--calibration", cal, "--out", out]}[command]


@pytest.mark.parametrize("command", ["predict", "validate", "export", "report", "compensate"])
@pytest.mark.parametrize("name,change,needle", CAL_CASES, ids=[c[0] for c in CAL_CASES])
def test_bad_calibration(w, tmp_path, command, name, change, needle):
    cal = _cal_case(w, tmp_path, change)
    argv = _calibration_command(w, tmp_path, command, cal)
    rc, _, err = call(*argv)
    assert_one_line(rc, err, cal, needle)
    assert not (tmp_path / "out").exists()


def test_urdf_changed_since_calibration(w, tmp_path):
    """The calibration's URDF was edited afterwards: refused (its sha256 no longer matches), never
    calibrated numbers on another nominal robot."""
    robot = tmp_path / "tiny.urdf"
    robot.write_text(urdf())
    ok("calibrate", w / "sim" / "identification.csv", "--robot", robot, "--out", tmp_path / "cal.json")
    robot.write_text(urdf({2: dict(xyz="0.31 0 0")}))
    for argv in (["predict", w / "q.csv", "--calibration", tmp_path / "cal.json", "--out", tmp_path / "o" / "p.csv"],
                 ["validate", w / "sim" / "validation.csv", "--calibration", tmp_path / "cal.json"],
                 ["export", tmp_path / "cal.json", "--out", tmp_path / "o"],
                 ["report", tmp_path / "cal.json", "--out", tmp_path / "o"]):
        rc, _, err = call(*argv)
        assert_one_line(rc, err, tmp_path / "cal.json", "sha256", "changed")
        assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- options
def _opt_cases(w, tmp_path):
    data, robot, out = w / "sim" / "identification.csv", w / "tiny.urdf", tmp_path / "out" / "o.json"
    return {
        "tip_unknown": (["calibrate", data, "--robot", robot, "--tip", "nope", "--out", out], "'nope'"),
        "tip_not_moved": (["calibrate", data, "--robot", robot, "--tip", "base_link", "--out", out], "base_link"),
        "model_dh54": (["calibrate", data, "--robot", robot, "--model", "dh54", "--out", out], "--model dh54"),
        "model_dh54_ident": (["identifiability", data, "--robot", robot, "--model", "dh54"], "--model dh54"),
        "prior_garbage": (["calibrate", data, "--robot", robot, "--prior", "garbage", "--out", out], "--prior"),
        "prior_negative": (["calibrate", data, "--robot", robot, "--prior", "-1", "--out", out], "--prior"),
        "prior_zero": (["calibrate", data, "--robot", robot, "--prior", "0", "--out", out], "--prior"),
        "prior_nan": (["calibrate", data, "--robot", robot, "--prior", "nan", "--out", out], "--prior"),
        "prior_inf": (["calibrate", data, "--robot", robot, "--prior", "inf", "--out", out], "--prior"),
        "method_de": (["calibrate", data, "--robot", robot, "--method", "de", "--out", out], "--method"),
        "targets_missing": (["calibrate", data, "--robot", robot, "--targets", tmp_path / "no.yaml", "--out", out],
                            "no.yaml"),
        "robot_unknown_name": (["calibrate", data, "--robot", "no_such_robot_xyz", "--out", out], "no_such_robot"),
        "simulate_poses_0": (["simulate", "--robot", robot, "--poses", 0, "--out", tmp_path / "out" / "s.csv"],
                             "--poses"),
        "simulate_noise": (["simulate", "--robot", robot, "--poses", 5, "--noise", "abc",
                            "--out", tmp_path / "out" / "s.csv"], "--noise"),
        "simulate_noise_negative": (["simulate", "--robot", robot, "--poses", 5, "--noise", "-1e-5",
                                     "--out", tmp_path / "out" / "s.csv"], "--noise"),
        "simulate_model_dh54": (["simulate", "--robot", robot, "--poses", 5, "--model", "dh54",
                                 "--out", tmp_path / "out" / "s.csv"], "dh54"),
        "simulate_truth_dir_out": (["simulate", "--robot", robot, "--poses", 5, "--truth", tmp_path / "out" / "t.json",
                                    "--out", tmp_path / "out" / "simdir"], "--truth"),
        "other_robot": (["validate", w / "sim" / "validation.csv", "--calibration", w / "cal.json", "--robot", "ur5"],
                        "not 'ur5'"),
        "other_tip": (["predict", w / "q.csv", "--calibration", w / "cal.json", "--tip", "l3",
                       "--out", tmp_path / "out" / "p.csv"], "tip frame"),
        "calibration_empty": (["validate", w / "sim" / "validation.csv", "--calibration", ""], "--calibration"),
        "calibration_missing": (["predict", w / "q.csv", "--calibration", tmp_path / "none.json",
                                 "--out", tmp_path / "out" / "p.csv"], "none.json"),
        "compensate_no_robot": (["compensate", w / "poses.csv", "--out", tmp_path / "out" / "c.csv",
                                 "--robot", robot, "--tip", "nope"], "'nope'"),
        "export_name": (["export", w / "cal.json", "--out", tmp_path / "out", "--name", "../x"], "--name"),
        "report_data_missing_joint": (["report", w / "cal.json", "--data", bad_csv(tmp_path, "missing_joint"),
                                       "--out", tmp_path / "out"], "missing joint column"),
        "report_data_nan": (["report", w / "cal.json", "--data", bad_csv(tmp_path, "nan_joint"),
                             "--out", tmp_path / "out"], "row 5, column j2"),
        "plan_poses_0": (["plan", "--robot", robot, "--poses", 0, "--out", tmp_path / "out" / "p.csv"], "--poses"),
        "plan_model_dh54": (["plan", "--robot", robot, "--poses", 5, "--model", "dh54",
                             "--out", tmp_path / "out" / "p.csv"], "--model dh54"),
        "plan_tip_unknown": (["plan", "--robot", robot, "--poses", 5, "--tip", "nope",
                              "--out", tmp_path / "out" / "p.csv"], "'nope'"),
        "plan_fixed_missing": (["plan", "--robot", robot, "--poses", 5, "--fixed", tmp_path / "no.csv",
                                "--out", tmp_path / "out" / "p.csv"], "no.csv"),
        "plan_fixed_degrees": (["plan", "--robot", robot, "--poses", 5, "--fixed", bad_csv(tmp_path, "degrees"),
                                "--out", tmp_path / "out" / "p.csv"], "outside the limits"),
    }


OPTION_CASES = ["tip_unknown", "tip_not_moved", "model_dh54", "model_dh54_ident", "prior_garbage",
                "prior_negative", "prior_zero", "prior_nan", "prior_inf", "method_de", "targets_missing",
                "robot_unknown_name", "simulate_poses_0", "simulate_noise", "simulate_noise_negative",
                "simulate_model_dh54", "simulate_truth_dir_out", "other_robot", "other_tip", "calibration_empty",
                "calibration_missing", "compensate_no_robot", "export_name", "report_data_missing_joint",
                "report_data_nan", "plan_poses_0", "plan_model_dh54", "plan_tip_unknown", "plan_fixed_missing",
                "plan_fixed_degrees"]


@pytest.mark.parametrize("case", OPTION_CASES)
def test_bad_option(w, tmp_path, case):
    argv, needle = _opt_cases(w, tmp_path)[case]
    rc, _, err = call(*argv)
    assert_one_line(rc, err, needle)
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- compensate's POSES.csv
POSE_CASES = [
    ("quat_zero", lambda h, r: [h] + [",".join(r[0].split(",")[:3] + ["0"] * 4)] + r[1:], "quaternion is zero"),
    ("nan", lambda h, r: [h] + ["nan" + r[0][r[0].index(","):]] + r[1:], "row 1, column x"),
    ("no_pose", lambda h, r: ["a,b"] + ["1,2"] * 3, "missing"),
    ("some_joints", lambda h, r: [h + ",j1"] + [x + ",0" for x in r], "j2"),
    ("header_only", lambda h, r: [h], "no"),
]


@pytest.mark.parametrize("name,edit,needle", POSE_CASES, ids=[c[0] for c in POSE_CASES])
def test_bad_poses_file(w, tmp_path, name, edit, needle):
    lines = (w / "poses.csv").read_text().splitlines()
    poses = _csv(tmp_path, name, edit(lines[0], lines[1:]))
    out = tmp_path / "out" / "c.csv"
    rc, _, err = call("compensate", poses, "--calibration", w / "cal.json", "--out", out)
    assert_one_line(rc, err, poses, needle)
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- nothing overwritten
@pytest.mark.parametrize("command", ["calibrate", "predict", "compensate", "simulate"])
def test_existing_output_kept_without_force_and_inputs_never(w, tmp_path, command):
    out = tmp_path / "existing.csv"
    out.write_text("precious\n")
    data, robot = w / "sim" / "identification.csv", w / "tiny.urdf"
    argv = {"calibrate": ["calibrate", data, "--robot", robot, "--out", out],
            "predict": ["predict", w / "q.csv", "--calibration", w / "cal.json", "--out", out],
            "compensate": ["compensate", w / "poses.csv", "--calibration", w / "cal.json", "--out", out],
            "simulate": ["simulate", "--robot", robot, "--poses", 5, "--out", out]}[command]
    rc, _, err = call(*argv)
    assert_one_line(rc, err, out, "already exists")
    assert out.read_text() == "precious\n"
    before = robot.read_bytes()
    rc, _, err = call(*(argv[:-1] + [robot, "--force"]))
    assert_one_line(rc, err, robot)
    assert robot.read_bytes() == before


def test_debug_keeps_exit_2_and_shows_the_traceback(w, tmp_path):
    robot = bad_urdf(tmp_path, "garbage")
    rc, _, err = call("--debug", "calibrate", w / "sim" / "identification.csv", "--robot", robot,
                      "--out", tmp_path / "c.json")
    assert rc == 2 and "Traceback" in err and err.startswith("iwr-calib: error: ")


def test_huge_urdf_refused_by_its_size(w, tmp_path, monkeypatch):
    from iwr_calib.serial import urdf_check

    robot = tmp_path / "huge.urdf"
    robot.write_text(urdf().replace("</robot>", "<!--" + "x" * 5000 + "--></robot>"))
    monkeypatch.setattr(urdf_check, "MAX_BYTES", 4096)
    rc, _, err = call("calibrate", w / "sim" / "identification.csv", "--robot", robot, "--out", tmp_path / "c.json")
    assert_one_line(rc, err, robot, "too large for a URDF")
    assert not (tmp_path / "c.json").exists()


def test_mimic_joint_off_the_chain_is_locked_and_accepted(w, tmp_path):
    """A gripper finger that mimics another joint does not move the tip: locked, the calibration is the same."""
    finger = ('<joint name="finger" type="prismatic"><parent link="l3"/><child link="f"/><origin xyz="0 0 0" '
              'rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/>'
              '<mimic joint="j3" multiplier="0.01"/></joint>')
    robot = tmp_path / "gripper.urdf"
    robot.write_text(urdf(extra_links=("f",)).replace("</robot>", finger + "</robot>"))
    ok("calibrate", w / "sim" / "identification.csv", "--robot", robot, "--out", tmp_path / "c.json")
    a, b = json.loads((tmp_path / "c.json").read_text()), json.loads((w / "cal.json").read_text())
    assert a["joints"] == ["j1", "j2", "j3"]
    assert [p["value"] for p in a["parameters"]] == pytest.approx([p["value"] for p in b["parameters"]], abs=1e-12)


# ----------------------------------------------------------------------------- mutation-testing kills (docs/mutation-testing.md, run 3)


def test_poses_file_units_and_trailing_empty_cells(w, tmp_path):
    """The desired-pose reader with a serial robot's columns: SI read as is; mm-deg positions / 1000 and
    joint degrees -> rad (by hand); a trailing empty cell (``...,0.3,``) is accepted, a trailing number is
    refused."""
    import numpy as np

    from iwr_calib.deploy.poses import read_desired_poses
    from iwr_calib.errors import InputError
    from iwr_calib.serial.family import FAMILY
    from iwr_calib.serial.load import load_serial

    robot = load_serial(str(w / "tiny.urdf"), "tool0")
    assert list(robot.joint_names) == ["j1", "j2", "j3"]
    spec = FAMILY.desired_pose_columns(robot, None)
    si = tmp_path / "si.csv"
    si.write_text("x,y,z,j1,j2,j3\n0.1,0.2,0.3,0.5,-0.25,1.0,\n0.4,-0.5,0.6,0,0,0\n")
    got = read_desired_poses(si, spec)
    assert np.array_equal(got.p, [[0.1, 0.2, 0.3], [0.4, -0.5, 0.6]]) and got.T is None
    assert np.array_equal(got.start, [[0.5, -0.25, 1.0], [0.0, 0.0, 0.0]]) and list(got.rows) == [1, 2]
    mm = tmp_path / "mm.csv"
    mm.write_text("x,y,z,j1,j2,j3\n100,200,300,90,-45,180\n")
    got = read_desired_poses(mm, spec, units="mm-deg")
    np.testing.assert_allclose(got.p, [[0.1, 0.2, 0.3]], rtol=1e-15)
    np.testing.assert_allclose(got.start, [[np.pi / 2, -np.pi / 4, np.pi]], rtol=1e-15)
    extra = tmp_path / "extra.csv"
    extra.write_text("x,y,z\n0.1,0.2,0.3,7\n")
    with pytest.raises(InputError, match="row 1: 4 cells, but the header has 3 columns"):
        read_desired_poses(extra, spec)


def test_provenance_fields_may_be_null(w, tmp_path):
    """The optional provenance and prior blocks of a serial CAL.json: null fields (or a null block) load, and
    predict gives the same numbers as with the original file."""
    good = (w / "pred.csv").read_text()
    cases = [("provenance", {"source": None, "sha256": None, "created": None}), ("provenance", None),
             ("prior", {"scale": None, "std": None, "cross_validation": None}), ("prior", None),
             ("targets", [dict(json.loads((w / "cal.json").read_text())["targets"][0], std=[2e-5, 1e-4])])]
    for field, prov in cases:
        cal = _mutated(w, tmp_path, field, prov)
        out = tmp_path / "p.csv"
        rc, _, err = call("predict", w / "q.csv", "--calibration", cal, "--out", out, "--force")
        assert rc == 0, (prov, err)
        assert out.read_text() == good


def test_every_optional_field_may_be_null(w, tmp_path):
    """The schema's contract: an optional top-level field of a serial CAL.json may be null; predict
    then gives the same numbers as with the original file."""
    from iwr_calib.serial.calschema import SERIAL_CALIBRATION_SCHEMA

    good = (w / "pred.csv").read_text()
    names = sorted(SERIAL_CALIBRATION_SCHEMA.optional)
    assert {"prior", "provenance", "identifiable", "noise", "base", "model", "method"} <= set(names)
    for field in names:
        cal = _mutated(w, tmp_path, field, None)
        out = tmp_path / "p.csv"
        rc, _, err = call("predict", w / "q.csv", "--calibration", cal, "--out", out, "--force")
        assert rc == 0, (field, err)
        assert out.read_text() == good, field


def test_prior_std_of_a_prismatic_offset_is_1_mm(tmp_path):
    """default_prior_std: a prismatic joint's offset 1 mm, a revolute one's 1 mrad, times the scale."""
    import numpy as np

    from iwr_calib.serial.load import load_serial
    from iwr_calib.serial.priors import default_prior_std

    path = tmp_path / "slide.urdf"
    path.write_text(urdf({2: {"kind": "prismatic", "axis": "1 0 0"}}))
    robot = load_serial(str(path), "tool0")
    s = default_prior_std(robot, 0.5)
    offsets = {p.element: s[i] for i, p in enumerate(robot.parameters) if p.kind == "offset"}
    assert robot.kinds[2] == "prismatic" and set(offsets) == {"j1", "j2", "j3"}
    np.testing.assert_allclose([offsets["j1"], offsets["j2"], offsets["j3"]], [0.5e-3] * 3, rtol=1e-12)


# ----------------------------------------------------------------------------- issue 27: URDF structure, names, limits
def _tree_urdf(kind: str) -> str:
    """``tiny`` with one structural defect (or, for the accepted cases, a legal oddity)."""
    lim = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
    extra = {
        # legal: a fixed joint's axis means nothing (FIGAROH's TIAGo, stock UR5)
        "fixed_zero_axis": '<link name="flange"/><joint name="fl" type="fixed"><parent link="tool0"/>'
                           '<child link="flange"/><axis xyz="0 0 0"/></joint>',
        "cycle": '<joint name="back" type="fixed"><parent link="l3"/><child link="l1"/></joint>',
        "self_loop": '<joint name="loop" type="fixed"><parent link="l2"/><child link="l2"/></joint>',
        "two_parents": f'<joint name="jy" type="revolute"><parent link="l1"/><child link="l3"/><axis xyz="0 0 1"/>'
                       f'{lim}</joint>',
        "two_roots": '<link name="orphan"/>',
    }
    if kind in extra:
        return urdf().replace("</robot>", extra[kind] + "</robot>")
    if kind == "no_limit":
        return urdf({1: dict(limit="")})
    if kind == "limit_no_effort":
        return urdf({1: dict(limit='<limit lower="-1" upper="1" velocity="1"/>')})
    if kind == "unknown_type":
        return urdf({1: dict(kind="hinge")})
    if kind == "no_type":
        return urdf().replace('name="j2" type="revolute"', 'name="j2"')
    if kind == "empty_robot":
        return '<?xml version="1.0"?>\n<robot name="empty"></robot>\n'
    if kind == "undefined_link":
        return urdf({1: dict(child="nowhere")})
    if kind == "missing_parent":
        return urdf().replace('<parent link="l1"/>', "")
    if kind == "mimic_no_joint":
        return urdf({2: dict(extra='<mimic multiplier="1"/>')})
    if kind == "robot_no_name":
        return urdf().replace('<robot name="tiny">', "<robot>")
    if kind == "joint_no_name":
        return urdf({1: dict(name="")})
    if kind == "dynamics_text":
        return urdf({2: dict(extra='<dynamics damping="abc"/>')})
    if kind == "safety_no_k_velocity":
        return urdf({2: dict(extra='<safety_controller k_position="1"/>')})
    if kind.startswith("column_"):            # a joint named like a measurement column
        return urdf({1: dict(name=kind[len("column_"):])})
    raise KeyError(kind)


#: (case, needles of the one line beyond the file name)
TREE_CASES = [
    ("cycle", ("kinematic loop", "j2", "j3", "back")),
    ("self_loop", ("kinematic loop", "loop")),
    ("two_parents", ("link 'l3'", "two parent joints", "j3", "jy")),
    ("no_limit", ("joint 'j2'", "<limit>")),
    ("limit_no_effort", ("joint 'j2'", "effort")),
    ("unknown_type", ("joint 'j2'", "'hinge'")),
    ("no_type", ("joint 'j2'", "no type")),
    ("empty_robot", ("no <link>",)),
    ("two_roots", ("root", "base_link", "orphan")),
    ("undefined_link", ("joint 'j2'", "'nowhere'")),
    ("missing_parent", ("joint 'j2'", "<parent")),
    ("mimic_no_joint", ("joint 'j3'", "<mimic")),
    ("robot_no_name", ("<robot>", "name")),
    ("joint_no_name", ("joint", "name")),
    ("dynamics_text", ("joint 'j3'", "damping")),
    ("safety_no_k_velocity", ("joint 'j3'", "k_velocity")),
]


def test_fixed_joint_axis_is_ignored(w, tmp_path):
    """A zero <axis> on a fixed joint is legal URDF: the robot loads, calibrate gives the same numbers."""
    robot = tmp_path / "flange.urdf"
    robot.write_text(_tree_urdf("fixed_zero_axis"))
    ok("calibrate", w / "sim" / "identification.csv", "--robot", robot, "--tip", "tool0", "--out", tmp_path / "c.json")
    a, b = json.loads((tmp_path / "c.json").read_text()), json.loads((w / "cal.json").read_text())
    assert [p["value"] for p in a["parameters"]] == pytest.approx([p["value"] for p in b["parameters"]], abs=1e-12)
    moving = urdf({1: dict(axis="0 0 0")})          # ... while a moving joint still needs one
    robot.write_text(moving)
    rc, _, err = call("simulate", "--robot", robot, "--poses", 5, "--out", tmp_path / "s.csv")
    assert_one_line(rc, err, robot, "joint 'j2'", "zero length")


_DRIVER = r"""
import json, os, sys
from iwr_calib import cli
res = {}
for name, argv in json.loads(sys.argv[1]):
    fd = os.open(os.path.join(sys.argv[2], name + ".err"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    sys.stderr.flush()
    saved = os.dup(2)
    os.dup2(fd, 2)
    try:
        try:
            rc = cli.main(argv)
        except SystemExit as exc:
            rc = exc.code
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)
        os.close(fd)
    res[name] = rc
print(json.dumps(res))
"""


def _run_driver(cases, tmp_path: Path) -> dict:
    """Run ``cli.main`` on each ``(name, argv)`` in ONE subprocess, file descriptor 2 of each call
    (native writes of urdfdom included) going to ``<name>.err``: ``{name: (rc, stderr text)}``."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).resolve().parents[1]),
                                                        os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps([(n, [str(a) for a in argv]) for n, argv in cases]),
                           str(tmp_path)], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-3000:])
    rcs = json.loads(proc.stdout.strip().splitlines()[-1])
    return {n: (rcs[n], (tmp_path / f"{n}.err").read_text()) for n, _ in cases}


def test_urdf_structure_one_line_and_nothing_native_on_stderr(w, tmp_path):
    """Cycles (a segfault of Pinocchio's parser), two parents, and what urdfdom prints on stderr (no
    <limit>, unknown type, empty robot, two roots, undefined link, no parent...): exit 2, and the
    WHOLE of file descriptor 2 is our one line, naming the file and the reason."""
    cases, paths = [], {}
    for kind, _ in TREE_CASES:
        paths[kind] = tmp_path / f"{kind}.urdf"
        paths[kind].write_text(_tree_urdf(kind))
        cases.append((kind, ["simulate", "--robot", paths[kind], "--poses", 5, "--out", tmp_path / "out" / f"{kind}.csv"]))
    cases.append(("predict_cycle", ["predict", w / "q.csv", "--robot", paths["cycle"], "--out", tmp_path / "out" / "p.csv"]))
    got = _run_driver(cases, tmp_path)
    for kind, needles in TREE_CASES + [("predict_cycle", TREE_CASES[0][1])]:
        rc, err = got[kind]
        robot = paths["cycle" if kind == "predict_cycle" else kind]
        assert_one_line(rc, err, robot, *needles)
        assert err == err.strip() + "\n", (kind, err)        # nothing else on fd 2
    assert not (tmp_path / "out").exists()


def test_cycle_in_the_real_command_line(tmp_path):
    """``python -m iwr_calib`` on a URDF with a loop: exit 2 and one line (it was a segfault, exit 139)."""
    import os
    import subprocess
    import sys

    robot = tmp_path / "loop.urdf"
    robot.write_text(_tree_urdf("cycle"))
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.run([sys.executable, "-m", "iwr_calib", "simulate", "--robot", str(robot), "--poses", "5",
                           "--out", str(tmp_path / "s.csv")], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert_one_line(proc.returncode, proc.stderr, robot, "kinematic loop", "back")
    assert proc.stderr.count("\n") == 1


def test_parser_messages_are_captured_when_the_checks_miss_them(tmp_path, monkeypatch):
    """A defect only urdfdom sees (here: the pre-checks switched off): its native message is caught
    at the file descriptor and becomes the reason in our line."""
    import os

    from iwr_calib.serial import load, urdf_check

    robot = tmp_path / "nolimit.urdf"
    robot.write_text(_tree_urdf("no_limit"))
    monkeypatch.setattr(urdf_check, "check_urdf", lambda path: set())
    r, wfd = os.pipe()
    saved = os.dup(2)
    os.dup2(wfd, 2)
    try:
        with pytest.raises(load.InputError) as exc:
            load.robot_from_urdf(robot)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(wfd)
    leaked = os.read(r, 65536).decode()
    os.close(r)
    assert leaked == ""
    msg = str(exc.value)
    assert msg.startswith(f"{robot}: ") and "does not specify limits" in msg and "\n" not in msg


COLUMN_NAMES = ["z1", "x", "qx2", "qw", "y12", "tip_x"]


@pytest.mark.parametrize("name", COLUMN_NAMES)
def test_joint_named_like_a_measurement_column_refused(tmp_path, name):
    """simulate would write a header ``j1,z1,j3,x1,y1,z1`` that no reader can read: refused at loading."""
    robot = tmp_path / "cols.urdf"
    robot.write_text(_tree_urdf(f"column_{name}"))
    out = tmp_path / "out" / "s.csv"
    rc, _, err = call("simulate", "--robot", robot, "--poses", 5, "--out", out)
    assert_one_line(rc, err, robot, f"joint {name!r}", "measurement column")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", ["x0", "xy", "q1", "tip", "qx_1", "X1"])
def test_joint_names_that_are_not_columns_accepted(tmp_path, name):
    robot = tmp_path / "cols.urdf"
    robot.write_text(_tree_urdf(f"column_{name}"))
    ok("simulate", "--robot", robot, "--poses", 5, "--out", tmp_path / "s.csv")
    assert (tmp_path / "s.csv").read_text().splitlines()[0].split(",")[:3] == ["j1", name, "j3"]


# ----------------------------------------------------------------------------- issue 27 F: a locked joint
def _locked(tmp_path: Path, value: float = 0.5) -> Path:
    robot = tmp_path / "locked.urdf"
    robot.write_text(urdf({1: dict(limit=LIMIT.format(lo=value, hi=value))}))
    return robot


def test_locked_joint_is_sampled_at_its_value(tmp_path):
    """lower = upper = 0.5: simulate and plan draw j2 = 0.5 exactly (it was drawn from [-pi, pi])."""
    import numpy as np

    from iwr_calib.serial.load import load_serial

    robot = _locked(tmp_path)
    rob = load_serial(str(robot))
    lo, hi = rob.limits()
    assert (lo[1], hi[1]) == (0.5, 0.5) and (lo[0], hi[0]) == (-2.0, 2.0)
    q = rob.random_configurations(200, np.random.default_rng(1), margin=0.1)
    assert np.all(q[:, 1] == 0.5) and np.ptp(q[:, 0]) > 3
    ok("simulate", "--robot", robot, "--poses", 20, "--noise", "none", "--out", tmp_path / "s.csv")
    rows = [r.split(",") for r in (tmp_path / "s.csv").read_text().splitlines()]
    assert rows[0][:3] == ["j1", "j2", "j3"] and {r[1] for r in rows[1:]} == {"0.5"}
    ok("plan", "--robot", robot, "--poses", 5, "--candidates", 40, "--out", tmp_path / "plan.csv")
    rows = [r.split(",") for r in (tmp_path / "plan.csv").read_text().splitlines()]
    col = rows[0].index("j2")
    assert {float(r[col]) for r in rows[1:]} == {0.5}


def test_locked_joint_reading_elsewhere_refused(tmp_path):
    """predict of j2 = 2.0 on a [0.5, 0.5] joint: refused naming row and column (it was accepted);
    0.5 and 0.5 + 1e-7 (a reading in degrees to 6 digits) are accepted."""
    robot = _locked(tmp_path)
    q = tmp_path / "q.csv"
    q.write_text("j1,j2,j3\n0.1,0.5,0.2\n0.1,0.5000001,0.2\n0.3,2.0,0.1\n")
    out = tmp_path / "out" / "p.csv"
    rc, _, err = call("predict", q, "--robot", robot, "--out", out)
    assert_one_line(rc, err, q, "row 3, column j2", "locked at 0.5")
    assert not (tmp_path / "out").exists()
    q.write_text("j1,j2,j3\n0.1,0.5,0.2\n0.1,0.5000001,0.2\n")
    ok("predict", q, "--robot", robot, "--out", out)


def test_zero_zero_limits_still_mean_no_limits(tmp_path):
    """lower = upper = 0 is what urdfdom gives when lower/upper are not written (ERD's double pendulum
    writes them so for joints that swing): a revolute joint is sampled in [-pi, pi], as before."""
    import numpy as np

    from iwr_calib.serial.load import load_serial

    rob = load_serial(str(_locked(tmp_path, 0.0)))
    lo, hi = rob.limits()
    assert (lo[1], hi[1]) == (-np.pi, np.pi)
    q = tmp_path / "q.csv"
    q.write_text("j1,j2,j3\n0.1,3.0,0.2\n")
    ok("predict", q, "--robot", _locked(tmp_path, 0.0), "--out", tmp_path / "p.csv")


# ----------------------------------------------------------------------------- issue 27: CAL.json nesting, BOM
@pytest.mark.parametrize("command", ["predict", "validate", "export", "report", "compensate"])
def test_deeply_nested_serial_calibration_refused(w, tmp_path, command):
    """A serial CAL.json nested 100 000 deep: one line naming the file (it was an internal RecursionError)."""
    cal = tmp_path / "deep.json"
    cal.write_text('{"robot": "serial", "x": ' + "[" * 100_000 + "]" * 100_000 + "}")
    argv = _calibration_command(w, tmp_path, command, cal)
    rc, _, err = call(*argv)
    assert_one_line(rc, err, cal, "nested")
    assert not (tmp_path / "out").exists()


def test_serial_calibration_with_a_bom_is_read(w, tmp_path):
    """A serial CAL.json with a UTF-8 BOM: recognised as serial and read, the same predictions."""
    cal = tmp_path / "bom.json"
    cal.write_bytes(b"\xef\xbb\xbf" + (w / "cal.json").read_bytes())
    ok("predict", w / "q.csv", "--calibration", cal, "--out", tmp_path / "p.csv")
    assert (tmp_path / "p.csv").read_text() == (w / "pred.csv").read_text()
    ok("validate", w / "sim" / "validation.csv", "--calibration", cal)


def test_a_default_tip_on_the_base_names_the_tips_to_give(capsys):
    """TIAGo's last URDF frame is a sensor on the base, moved by no joint: the one-line error says
    the default tip is the URDF's last frame and suggests tool frames by their joint counts, which
    are those of plain Pinocchio (the joints supporting the frame)."""
    example_robot_data = pytest.importorskip("example_robot_data")
    model = example_robot_data.load("tiago").model
    arm = len(model.supports[model.frames[model.getFrameId("arm_tool_link")].parentJoint]) - 1
    last = model.frames[len(model.frames) - 1].name
    rc = cli.main(["simulate", "--robot", "tiago", "--out", "/nonexistent/never", "--poses", "5"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert f"tip frame {last!r} of 'tiago' is not moved by any joint (the default tip is the URDF's last frame)" in err
    assert f"give --tip, e.g. arm_tool_link ({arm} joints)" in err and arm == 8


def test_mm_deg_scales_target_positions_not_quaternions(tmp_path, capsys):
    """A UR5 file with frame targets written in mm and degrees (positions x 1000, joint angles in
    degrees, quaternions as they are) reads as the SI file does, and validate gives the same
    numbers (the quaternions were once divided by 1000 too: "quaternion norm 0.001 is not 1")."""
    import csv
    import math

    import numpy as np

    from cli_run import ok
    from iwr_calib.family.registry import resolve
    from iwr_calib.serial.csvdata import read_serial_csv

    ok(capsys, "simulate", "--robot", "ur5", "--out", tmp_path / "sim", "--poses", "30", "--seed", "4")
    si = tmp_path / "sim" / "validation.csv"
    with open(si, newline="") as fh:
        rows = list(csv.DictReader(fh))
    names = list(rows[0])
    assert {"qx1", "qw1", "x1"} <= set(names) or {"qx", "qw", "x"} <= set(names)
    fam = resolve("ur5")
    rob = fam.load_robot("ur5")
    joints = set(rob.joint_names)

    def convert(name, text):
        if name in joints:
            return repr(math.degrees(float(text)))
        if name.rstrip("0123456789") in ("x", "y", "z"):
            return repr(float(text) * 1e3)
        return text

    mm = tmp_path / "validation_mm.csv"
    with open(mm, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for r in rows:
            w.writerow([convert(n, r[n]) for n in names])
    a, b = read_serial_csv(si, rob), read_serial_csv(mm, rob, units="mm-deg")
    np.testing.assert_allclose(b.q, a.q, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(b.p, a.p, rtol=1e-14, atol=1e-15)
    assert a.R is not None and b.R is not None
    np.testing.assert_allclose(b.R, a.R, rtol=0, atol=1e-15)
    ok(capsys, "calibrate", tmp_path / "sim" / "identification.csv", "--robot", "ur5", "--out", tmp_path / "cal.json")
    v_si = ok(capsys, "validate", si, "--calibration", tmp_path / "cal.json")
    v_mm = ok(capsys, "validate", mm, "--calibration", tmp_path / "cal.json", "--units", "mm-deg")
    assert v_si.splitlines()[-4:] == v_mm.splitlines()[-4:]
