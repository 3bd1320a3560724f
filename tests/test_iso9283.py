"""ISO 9283 figures (iwr_calib.metrology.iso9283, iso_files, jobs.iso9283, the CLI and the report page).

The figures are compared with a hand computation written here from the definitions (plain Python
loops over a small table, the n - 1 standard deviation spelled out), orientations built with
scipy's Rotation (an independent rotation-vector implementation).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from iwr_calib.cli.app import main
from iwr_calib.metrology import iso9283 as ISO

# ----------------------------------------------------------------------------- a small test, by hand
COMMANDED = {1: (1.0, 0.5, -0.2), 2: (0.8, 0.3, -0.4), 4: (1.2, 0.7, 0.0)}
# attained positions: 4 cycles of each position (m); errors of tens of micrometres
OFFSETS = {
    1: [(12e-6, -3e-6, 5e-6), (15e-6, -1e-6, 2e-6), (9e-6, -6e-6, 7e-6), (14e-6, -2e-6, 4e-6)],
    2: [(-20e-6, 8e-6, 1e-6), (-18e-6, 11e-6, -2e-6), (-23e-6, 6e-6, 3e-6), (-21e-6, 9e-6, 0.0)],
    4: [(5e-6, 30e-6, -11e-6), (2e-6, 27e-6, -14e-6), (7e-6, 33e-6, -9e-6), (4e-6, 29e-6, -12e-6)],
}
CMD_ROTVEC = {1: (0.1, -0.2, 0.3), 2: (0.0, 0.5, 0.0), 4: (-0.3, 0.1, 1.2)}
# attained orientation: R_c exp(w_j), w_j in rad (tens of microradians)
ROT_ERR = {
    1: [(20e-6, -5e-6, 1e-6), (24e-6, -8e-6, 3e-6), (17e-6, -2e-6, -1e-6), (21e-6, -6e-6, 2e-6)],
    2: [(-3e-6, 9e-6, 40e-6), (-1e-6, 12e-6, 44e-6), (-4e-6, 7e-6, 38e-6), (-2e-6, 10e-6, 41e-6)],
    4: [(0.0, 0.0, 0.0), (5e-6, 0.0, -5e-6), (-5e-6, 2e-6, 5e-6), (1e-6, -3e-6, 0.0)],
}
CYCLES = (1, 2, 3, 4)


def mean(xs):
    return sum(xs) / len(xs)


def sample_std(xs):
    m = mean(xs)
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1))


def attained(k):
    return [tuple(c + o for c, o in zip(COMMANDED[k], off)) for off in OFFSETS[k]]


def hand_position(k):
    pts = attained(k)
    m = [mean([p[i] for p in pts]) for i in range(3)]
    ap = [m[i] - COMMANDED[k][i] for i in range(3)]
    lj = [math.sqrt(sum((p[i] - m[i]) ** 2 for i in range(3))) for p in pts]
    out = {"AP_p": math.sqrt(sum(a * a for a in ap)), "AP_x": ap[0], "AP_y": ap[1], "AP_z": ap[2],
           "RP_l": mean(lj) + 3 * sample_std(lj)}
    for i, name in enumerate("abc"):
        angles = [w[i] for w in ROT_ERR[k]]
        out[f"AP_{name}"] = mean(angles)
        out[f"RP_{name}"] = 3 * sample_std(angles)
    return out


def hand_distance(a, b):
    pa, pb = attained(a), attained(b)
    D = [math.dist(x, y) for x, y in zip(pa, pb)]
    Dc = math.dist(COMMANDED[a], COMMANDED[b])
    out = {"AD_p": mean(D) - Dc, "RD_p": 3 * sample_std(D)}
    for i, name in enumerate("xyz"):
        d = [x[i] - y[i] for x, y in zip(pa, pb)]
        out[f"AD_{name}"] = mean(d) - (COMMANDED[a][i] - COMMANDED[b][i])
        out[f"RD_{name}"] = 3 * sample_std(d)
    return out


def quat_cmd(k):
    return Rotation.from_rotvec(CMD_ROTVEC[k]).as_quat()


def quat_attained(k, j):
    return (Rotation.from_rotvec(CMD_ROTVEC[k]) * Rotation.from_rotvec(ROT_ERR[k][j])).as_quat()


def write_files(tmp_path, *, orientation=True, measured_rows=None, commanded_rows=None, shuffle=True):
    head_q = ",qx,qy,qz,qw" if orientation else ""
    cmd = [f"position,x,y,z{head_q},q1,l1"]
    for k, c in COMMANDED.items():
        q = "," + ",".join(repr(float(v)) for v in quat_cmd(k)) if orientation else ""
        cmd.append(f"{k},{c[0]!r},{c[1]!r},{c[2]!r}{q},0.1,0.4")
    rows = []
    for k in COMMANDED:
        for j, p in enumerate(attained(k)):
            q = "," + ",".join(repr(float(v)) for v in quat_attained(k, j)) if orientation else ""
            rows.append(f"{CYCLES[j]},{k},{p[0]!r},{p[1]!r},{p[2]!r}{q}")
    if shuffle:
        rows = [rows[i] for i in np.random.default_rng(0).permutation(len(rows))]
    meas = [f"cycle,position,x,y,z{head_q}"] + rows
    mp, cp = tmp_path / "measured.csv", tmp_path / "cmd.csv"
    mp.write_text("\n".join(measured_rows if measured_rows is not None else meas) + "\n")
    cp.write_text("\n".join(commanded_rows if commanded_rows is not None else cmd) + "\n")
    return mp, cp


def run(capsys, *argv):
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


# ----------------------------------------------------------------------------- the definitions
def test_pose_characteristics_equal_the_hand_computation():
    for k in COMMANDED:
        Rc = Rotation.from_rotvec(CMD_ROTVEC[k]).as_matrix()
        R = np.array([Rotation.from_quat(quat_attained(k, j)).as_matrix() for j in range(4)])
        got = ISO.pose_characteristics(COMMANDED[k], attained(k), Rc, R)
        want = hand_position(k)
        for key, v in want.items():
            assert got[key] == pytest.approx(v, rel=1e-9, abs=1e-15), (k, key)
        assert got["n_cycles"] == 4


def test_rp_uses_the_sample_std():
    """Two cycles: l_1 = l_2 = |p1 - p2| / 2, S_l = 0; three cycles on a line: S_l with n - 1 = 2."""
    got = ISO.pose_characteristics([0, 0, 0], [[1e-6, 0, 0], [3e-6, 0, 0]])
    assert got["RP_l"] == pytest.approx(1e-6, rel=1e-12) and got["S_l"] == pytest.approx(0.0, abs=1e-20)
    got = ISO.pose_characteristics([0, 0, 0], [[0, 0, 0], [0, 0, 0], [3e-6, 0, 0]])
    lj = [1e-6, 1e-6, 2e-6]                              # distances from the mean (1e-6, 0, 0)
    s = math.sqrt(((1e-6 - 4e-6 / 3) ** 2 * 2 + (2e-6 - 4e-6 / 3) ** 2) / 2)
    assert got["S_l"] == pytest.approx(s, rel=1e-12)
    assert got["RP_l"] == pytest.approx(sum(lj) / 3 + 3 * s, rel=1e-12)
    with pytest.raises(ValueError):
        ISO.pose_characteristics([0, 0, 0], [[0, 0, 0]])


def test_distance_characteristics_equal_the_hand_computation():
    got = ISO.distance_characteristics(COMMANDED[2], COMMANDED[4], attained(2), attained(4))
    for key, v in hand_distance(2, 4).items():
        assert got[key] == pytest.approx(v, rel=1e-9, abs=1e-15), key


def test_iso9283_pairs_the_distance_by_cycle():
    cmd = {k: (np.array(c), None) for k, c in COMMANDED.items()}
    att = {k: (np.array(CYCLES), np.array(attained(k)), None) for k in COMMANDED}
    # position 4 measured in another order: the pairing must follow the cycle numbers
    order = [2, 0, 3, 1]
    att[4] = (np.array(CYCLES)[order], np.array(attained(4))[order], None)
    res = ISO.iso9283(cmd, att, (2, 4))
    assert res["distance"]["RD_p"] == pytest.approx(hand_distance(2, 4)["RD_p"], rel=1e-9)
    assert list(res["positions"]) == ["1", "2", "4"]
    assert "AP_a" not in res["positions"]["1"]


# ----------------------------------------------------------------------------- the command
@pytest.mark.parametrize("shuffle", [False, True])
def test_cli_writes_the_figures(tmp_path, capsys, shuffle):
    mp, cp = write_files(tmp_path, shuffle=shuffle)
    out = tmp_path / "iso.json"
    rc, stdout, err = run(capsys, "iso9283", mp, "--commanded", cp, "--out", out, "--report")
    assert rc == 0, err
    res = json.loads(out.read_text())
    assert set(res["positions"]) == {"1", "2", "4"}
    for k in COMMANDED:
        f = res["positions"][str(k)]
        assert {"AP_p", "AP_x", "AP_y", "AP_z", "RP_l", "AP_a", "AP_b", "AP_c", "RP_a", "RP_b", "RP_c"} <= set(f)
        for key, v in hand_position(k).items():
            assert f[key] == pytest.approx(v, rel=1e-9, abs=1e-15), (k, key)
    d = res["distance"]
    assert d["pair"] == [2, 4]
    for key, v in hand_distance(2, 4).items():
        assert d[key] == pytest.approx(v, rel=1e-9, abs=1e-15), key
    assert res["orientation"] is True and "log(R_c^T R_j)" in res["orientation_convention"]
    assert "fewer than the 30 cycles" in res["notes"][0]
    assert "AP_p (mm)" in stdout and "iso.json" in stdout
    html = (tmp_path / "iso_report.html").read_text()
    for sid in ("summary", "positions", "figures", "scatter", "distance", "notes"):
        assert f'<section id="{sid}">' in html
    assert html.count("data:image/png;base64,") == 2
    assert "http://" not in html and "https://" not in html and "<script" not in html
    assert f"{hand_position(1)['RP_l'] * 1e6:.2f}" in html


def test_cli_other_pair_mm_units_and_positions_only(tmp_path, capsys):
    mp, cp = write_files(tmp_path, orientation=False)
    out = tmp_path / "iso.json"
    assert run(capsys, "iso9283", mp, "--commanded", cp, "--out", out, "--distance", "1,4")[0] == 0
    res = json.loads(out.read_text())
    assert res["distance"]["pair"] == [1, 4] and res["orientation"] is False
    assert "AP_a" not in res["positions"]["1"]
    assert res["distance"]["AD_p"] == pytest.approx(hand_distance(1, 4)["AD_p"], rel=1e-9)
    # the same test in millimetres
    mm = tmp_path / "mm"
    mm.mkdir()
    lines = mp.read_text().splitlines()
    scaled = [lines[0]] + [",".join(c if j < 2 else repr(float(c) * 1000) for j, c in enumerate(r.split(",")))
                           for r in lines[1:]]
    cl = cp.read_text().splitlines()
    cscaled = [cl[0]] + [",".join(c if j not in (1, 2, 3) else repr(float(c) * 1000) for j, c in enumerate(r.split(",")))
                         for r in cl[1:]]
    mp2, cp2 = write_files(mm, measured_rows=scaled, commanded_rows=cscaled)
    assert run(capsys, "iso9283", mp2, "--commanded", cp2, "--out", mm / "iso.json", "--units", "mm-deg")[0] == 0
    res2 = json.loads((mm / "iso.json").read_text())
    assert res2["positions"]["2"]["RP_l"] == pytest.approx(res["positions"]["2"]["RP_l"], rel=1e-6)


def test_without_p2_p4_no_distance_and_a_note(tmp_path, capsys):
    mp, cp = write_files(tmp_path)
    keep = [r for r in mp.read_text().splitlines() if not r.split(",")[1] == "4"]
    mp.write_text("\n".join(keep) + "\n")
    out = tmp_path / "iso.json"
    assert run(capsys, "iso9283", mp, "--commanded", cp, "--out", out)[0] == 0
    res = json.loads(out.read_text())
    assert res["distance"] is None and any("no distance characteristics" in n for n in res["notes"])


def _measured_lines(tmp_path):
    mp, _ = write_files(tmp_path, orientation=False, shuffle=False)
    return mp.read_text().splitlines()


@pytest.mark.parametrize("case, message", [
    ("missing column", "measured.csv: header: column 'cycle' is missing (expected cycle,position,x,y,z"),
    ("one cycle", "measured.csv: position 1 has 1 cycle (row 1); its repeatability needs at least 2 cycles"),
    ("unknown position", "measured.csv: row 2, column position: position 7 is not in"),
    ("text in a number", "measured.csv: row 3, column y: 'abc' is not a number"),
    ("decimal comma", "measured.csv: row 3, column y: '0,5' is not a number; use '.' as the decimal separator"),
    ("whole number", "measured.csv: row 2, column cycle: 1.5 is not a whole number"),
    ("twice", "measured.csv: rows 1 and 2: cycle 1 of position 1 appears twice"),
    ("partial quaternion", "measured.csv: header: orientation columns qw are missing"),
    ("millimetres", "the file looks like millimetres; use --units mm-deg"),
    ("pair not measured", "--distance 2,5: position 5 is not measured in"),
    ("commanded twice", "cmd.csv: rows 1 and 4: position 1 is commanded twice"),
    ("commanded missing", "cmd.csv: header: column 'position' is missing"),
])
def test_bad_files_are_one_line_exit_2(tmp_path, capsys, case, message):
    lines = _measured_lines(tmp_path)
    mp, cp = tmp_path / "measured.csv", tmp_path / "cmd.csv"
    extra = []
    if case == "missing column":
        lines = [",".join(r.split(",")[1:]) for r in lines]
    elif case == "one cycle":
        lines = [lines[0], lines[1]] + [r for r in lines[2:] if r.split(",")[1] != "1"]
    elif case == "unknown position":
        cells = lines[2].split(",")
        lines[2] = ",".join([cells[0], "7"] + cells[2:])
    elif case in ("text in a number", "decimal comma"):
        cells = lines[3].split(",")
        lines[3] = ",".join(cells[:3] + (['"0,5"'] if case == "decimal comma" else ["abc"]) + cells[4:])
    elif case == "whole number":
        lines[2] = "1.5" + lines[2][1:]
    elif case == "twice":
        lines[2] = "1" + lines[2][1:]
    elif case == "partial quaternion":
        lines = [lines[0] + ",qx,qy,qz"] + [r + ",0,0,0" for r in lines[1:]]
    elif case == "millimetres":
        cells = lines[1].split(",")
        lines[1] = ",".join(cells[:2] + ["1000.0"] + cells[3:])
    elif case == "pair not measured":
        extra = ["--distance", "2,5"]
    if case.startswith("commanded"):
        cmd = cp.read_text().splitlines()
        if case == "commanded twice":
            cmd.append(cmd[1])
        else:
            cmd = [",".join(r.split(",")[1:]) for r in cmd]
        cp.write_text("\n".join(cmd) + "\n")
    mp.write_text("\n".join(lines) + "\n")
    if case == "pair not measured":
        cp.write_text(cp.read_text() + "5,0.0,0.0,0.0,0.1,0.4\n")
    rc, out, err = run(capsys, "iso9283", mp, "--commanded", cp, "--out", tmp_path / "iso.json", *extra)
    assert rc == 2, err
    assert message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "iso.json").exists()


def test_outputs_are_safe(tmp_path, capsys):
    mp, cp = write_files(tmp_path)
    rc, _, err = run(capsys, "iso9283", mp, "--commanded", cp, "--out", mp, "--force")
    assert rc == 2 and "refusing to overwrite the input file" in err
    out = tmp_path / "iso.json"
    out.write_text("{}")
    rc, _, err = run(capsys, "iso9283", mp, "--commanded", cp, "--out", out)
    assert rc == 2 and "already exists; use --force" in err
    rc, _, err = run(capsys, "iso9283", mp, "--out", out, "--force")
    assert rc == 2 and "--commanded CMD.csv" in err
    rc, _, err = run(capsys, "iso9283", mp, "--commanded", cp, "--out", out, "--force", "--side", "0.3")
    assert rc == 2 and "--side only with --plan" in err
    rc, _, err = run(capsys, "iso9283", mp, "--commanded", cp, "--out", out, "--force", "--distance", "2,2")
    assert rc == 2 and "the two positions must differ" in err
    rc, _, err = run(capsys, "iso9283", "--plan", mp, "--out", tmp_path / "c.csv")
    assert rc == 2 and "belong to the analysis of a test" in err


def test_the_pure_computation_imports_nothing_heavy():
    code = ("import sys, iwr_calib.metrology.iso9283; "
            "print(sorted(m for m in ('pinocchio', 'scipy', 'matplotlib', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
