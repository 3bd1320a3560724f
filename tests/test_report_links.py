"""The report's per-pose links (plots and table -> the 3-D view at that pose) and per-target errors."""

from __future__ import annotations

import re

import numpy as np
import pytest

from iwr_calib.calibrate.calfile import load_calibration
from iwr_calib.calibrate.validate import pose_errors
from iwr_calib.present.animation import Target
from iwr_calib.present.report import write_report
from test_report import _read, robot, small  # noqa: F401  (fixtures)


def _cells(text: str, n: int) -> list[str]:
    row = re.search(rf'<tr id="pose-{n}">(.*?)</tr>', text, re.S)
    assert row, f"no table row for pose {n}"
    return re.findall(r"<td[^>]*>(.*?)</td>", row.group(1))


def test_plots_and_table_link_to_pose_numbers(small, robot, tmp_path):  # noqa: F811
    data = _read(small["valid"], robot)
    rows = [int(r) for r in data.rows]
    after = pose_errors(load_calibration(small["cal"]).geometry, data)
    offset = np.array([0.04, 0.0, -0.02])
    meas_b = data.position + offset
    meas_b[2] = np.nan  # unseen in the third pose
    pred_b = data.position + offset + [1e-4, 0, 0]  # 0.1 mm off where seen
    tb = Target("sphere_b", meas_b, before=None, after=pred_b)
    out = tmp_path / "rep"
    text = write_report(small["cal"], data=small["valid"], out_dir=out, targets=[tb]).read_text(encoding="utf-8")
    # each bar group of the 3 per-pose charts (2 panels each) links to the view at that pose
    links = re.findall(r'<a href="view\.html#pose=(\d+)" title="pose \d+" aria-label="pose \d+" '
                       r'style="left:([\d.]+)%;top:([\d.]+)%;width:([\d.]+)%;height:([\d.]+)%"></a>', text)
    assert len(links) == 3 * 2 * len(rows)
    assert [int(x[0]) for x in links[:len(rows)]] == rows
    box = np.array([[float(v) for v in x[1:]] for x in links])
    assert np.all(box >= 0) and np.all(box[:, 0] + box[:, 2] <= 100.001) and np.all(box[:, 1] + box[:, 3] <= 100.001)
    lefts = box[:len(rows), 0]
    assert np.all(np.diff(lefts) > 0)  # left to right in pose order
    # the per-pose table: one row per pose number, linked, with the calibrated robot's errors
    for i, n in enumerate(rows):
        cells = _cells(text, n)
        assert cells[0] == f'<a href="view.html#pose={n}" title="the 3-D view at pose {n}">{n}</a>'
        assert float(cells[2]) == pytest.approx(1e3 * after["position"][i], abs=6e-5)
        assert float(cells[4]) == pytest.approx(np.degrees(after["rotation"][i]), abs=6e-6)
    # per-target errors: the tool, and the extra target (seen in all poses but one)
    tgt = re.search(r"<td class=\"l\">sphere_b</td><td class=\"l\">(\d+) of (\d+)</td><td>(.*?)</td><td>(.*?)</td>"
                    r"<td>([\d.]+)</td><td>([\d.]+)</td>", text)
    assert tgt and tgt.group(1, 2) == (str(len(rows) - 1), str(len(rows)))
    assert tgt.group(3) == "-"  # no prediction before
    assert float(tgt.group(5)) == pytest.approx(0.1, abs=1e-4) and float(tgt.group(6)) == pytest.approx(0.1, abs=1e-4)
    tool = re.search(r"<td class=\"l\">tool</td><td class=\"l\">(\d+) of \d+</td><td>[\d.]+</td><td>[\d.]+</td>"
                     r"<td>([\d.]+)</td>", text)
    assert tool and float(tool.group(2)) == pytest.approx(1e3 * np.sqrt(np.mean(after["position"] ** 2)), abs=6e-5)
    # the view starts at the first pose, labelled with its number, and shows the extra target
    view = (out / "view.html").read_text(encoding="utf-8")
    assert f"pose {rows[0]} (1 of {len(rows)})" in view and "target sphere_b" in view
    # without a view the links go to the table rows
    text = write_report(small["cal"], data=small["valid"], out_dir=tmp_path / "nv", view=False).read_text()
    assert text.count(f'href="#pose-{rows[0]}"') == 6 and "view.html#" not in text
