"""The report's stiffness section (issue 25 item 3: identified stiffnesses next to nominal; item 7:
Publication 4's deflection map in the report)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from iwr_calib.cli.app import main
from iwr_calib.present.report_stiffness import stiffness_rows, stiffness_section


def test_rows_by_hand():
    block = {"joints": [
        {"joint": "q1", "quantity": "stiffness", "value": 2.5e7, "std": 1.0e6, "nominal": 5e7, "unit": "N/m",
         "identified": True},
        {"joint": "l3", "quantity": "hose_bulk_modulus", "value": 7e8, "std": None, "nominal": 7e8, "unit": "Pa",
         "identified": False}]}
    assert stiffness_rows(block) == [("q1", "stiffness", "5e+07", "2.5e+07 +/- 1e+06", "0.500", "N/m"),
                                     ("l3", "hose bulk modulus", "7e+08", "held at nominal", "1", "Pa")]
    assert "no stiffness was identified" in stiffness_section({})


@pytest.fixture(scope="module")
def loaded_report(tmp_path_factory):
    d = tmp_path_factory.mktemp("loaded")
    assert main(["simulate", "--poses", "60", "--validation-poses", "5", "--loads", "3000,300", "--seed", "2",
                 "--out", str(d / "sim")]) == 0
    assert main(["calibrate", str(d / "sim" / "identification.csv"), "--out", str(d / "c.json"), "--quiet"]) == 0
    assert main(["report", str(d / "c.json"), "--out", str(d / "rep")]) == 0
    return json.loads((d / "c.json").read_text()), (d / "rep" / "report.html").read_text()


def test_report_shows_the_calibration_file_s_stiffness(loaded_report):
    cal, html = loaded_report
    body = re.search(r'<section id="stiffness">(.*?)</section>', html, re.S).group(1)
    cells = re.findall(r"<tr><td class=\"l\">(q[1-4]|l[1-6])</td>.*?<td>([^<]*)</td><td>([^<]*)</td><td>([^<]*)</td>",
                       body)
    assert [c[0] for c in cells] == ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6"]
    for (joint, nominal, identified, ratio), j in zip(cells, cal["stiffness"]["joints"]):
        assert j["joint"] == joint and float(nominal) == pytest.approx(j["nominal"], rel=1e-3)
        if j["identified"]:
            assert float(identified.split(" +/- ")[0]) == pytest.approx(j["value"], rel=1e-3)
            assert float(ratio) == pytest.approx(j["value"] / j["nominal"], abs=1e-3)
    # the deflection table: the whole robot deflects more than either subsystem alone, by the map's numbers
    rows = re.findall(r"<td class=\"l\">(whole robot|carriage alone|hexapod alone)</td><td>([0-9.]+)</td>", body)
    med = {k: float(v) for k, v in rows}
    assert med["whole robot"] > max(med["carriage alone"], med["hexapod alone"]) > 0
    assert "deflection map" in body and np.isfinite(list(med.values())).all()
