"""The one calibration report, for every robot family (issue 24): the same writer and 3-D view,
what differs asked from the family.

* each family's page has its family's sections, in its order (``family.report_sections``), and its
  before/after table holds ``validate``'s numbers, its per-pose table the distances the test
  computes from the family's ``predict`` and the CSV's measured points, its parameter table
  CAL.json's values (converted to mm / mdeg here);
* the 3-D view shows the poses asked for, the measured points of the CSV's rows at those poses;
* a third family (a stub, no robot) gets a page through the same writer without any edit to it;
* the old names (``present.serial_report``, ``present.serial_view``, ``present.report.SECTIONS``) still import.
"""

from __future__ import annotations

import csv
import html
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from iwr_calib.present.report import write_report
from report_tables import section_rows
from test_report import robot, small  # noqa: F401  (fixtures: a small IWR calibration)

pytest.importorskip("example_robot_data")

from test_serial_report import sim  # noqa: E402,F401  (fixture: a ur5 calibration)


def _rows(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(params=["iwr", "serial"])
def case(request):
    """(family, CAL.json, validation CSV, the CSV's columns of the tool / first target)."""
    from iwr_calib.family.registry import family_named

    if request.param == "iwr":
        s = request.getfixturevalue("small")
        return family_named("iwr"), Path(s["cal"]), Path(s["valid"]), ("x", "y", "z")
    d = request.getfixturevalue("sim")["dir"]
    return family_named("serial"), d / "cal.json", d / "sim" / "validation.csv", ("x1", "y1", "z1")


def test_each_family_s_page_its_sections_and_numbers(case, tmp_path):
    from iwr_calib.jobs.report import report_file
    from iwr_calib.jobs.validate import validate_file

    fam, cal_path, valid, cols = case
    text = report_file(cal_path, data=valid, out_dir=tmp_path / "rep", view=False).read_text()
    assert re.findall(r'<section id="([^"]+)">', text) == list(fam.report_sections)
    assert ("prior" in fam.report_sections) == (fam.name == "serial")
    assert {"stiffness", "uncertainty"} <= set(fam.report_sections)         # shared sections, both families
    assert ("convergence" in fam.report_sections) == (fam.name == "iwr")    # DE: the IWR only
    # before/after: validate's statistics (mm)
    res = validate_file(str(valid), str(cal_path))
    ba = {r[0]: r for r in section_rows(text, "validation")}
    for label, key in (("RMS position (mm)", "pos_rms_m"), ("Max. position (mm)", "pos_max_m")):
        assert ba[label][1:3] == [f"{res['before'][key] * 1e3:.4f}", f"{res['after'][key] * 1e3:.4f}"]
    assert ("RMS leg error (mm)" in ba) == (fam.name == "iwr")
    # per pose, after: |predicted - measured| of the tool (first target) by the family's predict
    cal = fam.load_calibration(cal_path)
    rob = fam.robot_for(None, None, cal)
    rows = _rows(valid)
    readings = np.array([[float(r[c]) for c in fam.reading_names(rob)] for r in rows])
    measured = np.array([[float(r[c]) for c in cols] for r in rows])
    pred = fam.predict(rob, cal, readings)
    P = pred.targets[:, 0, :3, 3] if pred.targets.shape[1] else pred.tool[:, :3, 3]
    e = np.linalg.norm(P - measured, axis=1)
    per_pose = [r for r in section_rows(text, "pose-errors") if len(r) == 5]
    assert [r[0] for r in per_pose] == [str(i) for i in range(1, len(rows) + 1)]
    assert [r[2] for r in per_pose] == [f"{x * 1e3:.4f}" for x in e]
    # parameters: CAL.json's values in mm or mdeg
    d = json.loads(cal_path.read_text())
    params = {r[0]: r for r in section_rows(text, "parameters")}
    checked = 0
    for p in d["parameters"]:
        if p["unit"] in ("m", "rad"):
            f = 1e3 if p["unit"] == "m" else 1e3 * 180 / math.pi
            assert params[p["name"]][3] == f"{p['value'] * f:.5f}", p["name"]
            checked += 1
    assert checked > 20
    summary = {r[0]: r[1] for r in section_rows(text, "summary")}
    assert summary["poses used"].startswith(f"{d['fit']['n_used']} of {d['fit']['n_poses']}")


def test_the_view_shows_the_poses_asked_for(case):
    from iwr_calib.present.report_view import pose_view, shown_poses

    fam, cal_path, valid, cols = case
    cal = fam.load_calibration(cal_path)
    rob = fam.robot_for(None, None, cal)
    errors = fam.report_errors(rob, cal, fam.report_data(rob, cal, valid, "si"))
    scene, words = pose_view(fam, rob, cal, errors, title="t", max_poses=3)
    idx = shown_poses(errors.n, 3)
    assert len(idx) == 3 and idx[0] == 0 and idx[-1] == errors.n - 1
    assert scene.pose_table.n == 3 and words.startswith(f"3 of the {errors.n} poses")
    measured = np.array([[float(r[c]) for c in cols] for r in _rows(valid)])
    first = "measured/point" if fam.name == "iwr" else "measured/target1"
    np.testing.assert_allclose(scene.pose_table.channel(first).T[:, :3, 3], measured[idx], rtol=0, atol=1e-12)
    paths = scene.object_paths()
    assert any(p.startswith("/meshcat/calibrated/") for p in paths) and any(p.startswith("/meshcat/nominal/")
                                                                             for p in paths)


class StubFamily:
    """A family with no robot: the writer's shared sections, its own summary, a view without data."""

    name = "stub"
    report_sections = ("summary", "validation", "pose-errors", "parameters", "identifiability", "outliers", "view",
                       "provenance")

    def load_calibration(self, path):
        class Cal:
            data = json.loads(Path(path).read_text())
        return Cal()

    def robot_for(self, robot_name, tip, cal):
        return "stub robot"

    def report_data(self, rob, cal, path, units="si"):
        raise AssertionError("no data to read")

    def report_section(self, sid, page):
        return ("Summary", f"<p>stub {page.d['robot_name']}</p>") if sid == "summary" else None

    def draw_report_robots(self, scene, rob, cal, view, idx, numbers):
        from iwr_calib.family.report_records import DrawnRobots

        assert view is None
        scene.add_triad("stub/base", np.eye(4))
        self.scene = scene
        return DrawnRobots([], [], "the stub's base frame", label="no data")


def test_a_third_family_gets_the_same_page(tmp_path):
    cal = {"format": "iwr-calib/calibration", "robot": "stub", "robot_name": "planar", "model": "full",
           "parameters": [{"name": "a.point.x", "element": "a", "kind": "point", "axis": "x", "unit": "m",
                           "value": 1.5e-3, "std": 2e-4, "identifiable": True}],
           "identifiability": {"rank": 1, "n_parameters": 1}, "fit": {}, "provenance": {}}
    path = tmp_path / "cal.json"
    path.write_text(json.dumps(cal))
    stub = StubFamily()
    text = html.unescape(write_report(path, out_dir=tmp_path / "rep", family=stub).read_text())
    assert re.findall(r'<section id="([^"]+)">', text) == list(StubFamily.report_sections)
    assert "stub planar" in text and "No data given" in text
    assert section_rows(text, "parameters")[0][3] == "1.50000" and "the stub's base frame" in text
    assert (tmp_path / "rep" / "view.html").is_file()
    assert any(p.startswith("/meshcat/stub/base") for p in stub.scene.object_paths())
    assert stub.scene.recorder.label == "no data"

    class Missing(StubFamily):
        report_sections = ("summary", "nonsense")

    with pytest.raises(TypeError, match="nonsense"):
        write_report(path, out_dir=tmp_path / "rep2", family=Missing(), view=False)


def test_old_names_still_import():
    from iwr_calib.family.registry import family_named
    from iwr_calib.present.report import SECTIONS
    from iwr_calib.present.serial_report import SERIAL_SECTIONS, prior_words, write_serial_report
    from iwr_calib.present.serial_view import skeleton_points
    from iwr_calib.serial import report, view

    assert SECTIONS == family_named("iwr").report_sections
    assert SERIAL_SECTIONS == family_named("serial").report_sections
    assert (write_serial_report, prior_words) == (report.write_serial_report, report.prior_words)
    assert skeleton_points is view.skeleton_points
    assert prior_words(None) == "none (--prior none)"
    assert prior_words({"scale": 2.0}) == "scale 2 x the default std (--prior SCALE)"
