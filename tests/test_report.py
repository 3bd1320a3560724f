"""Tests of the calibration report (iwr_calib.present.report), its figures (iwr_calib.present.plots) and the demo."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from iwr_calib.present import plots as P
from iwr_calib.model import se3
from iwr_calib.calibrate.calfile import load_calibration, save_calibration
from iwr_calib.thesis.demo import limit_blas_threads, run_demo
from iwr_calib.errors import DataError, OutputError
from iwr_calib.calibrate.identify import calibrate
from iwr_calib.measure.csvio import Measurements, read_measurements, write_measurements
from iwr_calib.calibrate.objectives import Dataset
from iwr_calib.present.report import write_report
from iwr_calib.iwr.family import FAMILY as IWR
from iwr_calib.model.robot import load_robot
from iwr_calib.iwr.simulation import simulate
from iwr_calib.calibrate.validate import before_after, pose_errors

SECTIONS = IWR.report_sections
URL = re.compile(r"(?:https?|ftp|wss?):|(?:src|href)\s*=\s*[\"']?//", re.IGNORECASE)


def _write(path: Path, d: Dataset) -> Path:
    meas = Measurements(q=d.q, legs=d.legs, position=d.T_M_T[:, :3, 3], quat=se3.matrix_to_quat(d.T_M_T[:, :3, :3]))
    return write_measurements(path, meas)


def _read(path: Path, robot) -> Dataset:
    return Dataset.from_measurements(read_measurements(path, ranges=robot.ranges))


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def small(robot, tmp_path_factory):
    """A small simulated poe60 calibration saved as CAL.json, with a synthetic DE history."""
    d = tmp_path_factory.mktemp("small")
    with limit_blas_threads(1):
        ex = simulate(robot, model="poe60", errors="thesis", n_identification=20, n_validation=8, seed=3)
        ident = _write(d / "identification.csv", ex.identification)
        valid = _write(d / "validation.csv", ex.validation)
        cal = calibrate(robot, _read(ident, robot), model="poe60", register=False)
    cal.history = [{"generation": g, "cost": 1e6 * 0.9**g + 100.0, "seconds": 0.01 * g} for g in range(1, 41)]
    path = save_calibration(cal, d / "cal.json", inputs=[ident], extra_provenance={"seed": 3})
    truth = {"model": "poe60", "parameters": [dict(p.to_dict(), value=float(v))
                                              for p, v in zip(ex.model.parameters, ex.theta_true)]}
    return {"dir": d, "cal": path, "ident": ident, "valid": valid, "truth": truth, "ex": ex}


# ----------------------------------------------------------------------------- plots
def test_plots_return_figures_and_write_png(small, robot, tmp_path):
    ex = small["ex"]
    data = _read(small["valid"], robot)
    cal = load_calibration(small["cal"])
    before = pose_errors(robot.geometry, data)
    after = pose_errors(cal.geometry, data)
    after["rotation_vectors"] = P.rotation_vectors(after["predicted"], data.T_M_T)
    assert np.allclose(np.linalg.norm(after["rotation_vectors"], axis=1), after["rotation"], atol=1e-12)
    figs = [P.plot_pose_errors(before, after, quantity=q) for q in ("position", "orientation", "legs")]
    figs.append(P.plot_error_histograms(before, after))
    figs.append(P.plot_convergence(cal.data["history"], path=tmp_path / "conv.png"))
    ident = cal.data["identifiability"]
    figs.append(P.plot_singular_values(ident["singular_values"], rank=ident["rank"]))
    params = cal.data["parameters"]
    factors, units = zip(*(P.display_unit(p, robot.geometry.kinds) for p in params))
    figs.append(P.plot_parameter_comparison([p["name"] for p in params], [p["value"] for p in params],
                                            ex.theta_true, [p["std"] or np.nan for p in params], factors=factors,
                                            units=units))
    assert all(isinstance(f, Figure) for f in figs)
    assert len(figs[0].axes) == 2 and len(figs[-1].axes) == 2 * len(set(units))   # before/after; unit panels
    P.save_png(figs[2], tmp_path / "legs.png")
    for name in ("conv", "legs"):
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # figures are not overwritten without force
    with pytest.raises(OutputError):
        P.plot_convergence(cal.data["history"], path=tmp_path / "conv.png")
    P.plot_convergence(cal.data["history"], path=tmp_path / "conv.png", force=True)
    with pytest.raises(DataError):
        P.plot_pose_errors(before, quantity="speed")
    with pytest.raises(DataError):
        P.plot_convergence([])


def test_display_units():
    from iwr_calib.calibrate.parameters import Parameter

    kinds = ("prismatic", "prismatic", "revolute", "revolute")
    assert P.display_unit(Parameter("A1", "point", "x"), kinds) == (1e3, "mm")
    f, u = P.display_unit(Parameter("q3", "offset"), kinds)
    assert u == "mdeg" and math.isclose(f, 1e3 * 180 / math.pi)
    assert P.display_unit(Parameter("q3", "twist", "vx"), kinds)[1] == "mm"       # revolute: moment, m
    assert P.display_unit(Parameter("q1", "twist", "vx"), kinds)[1] == "1e-3"     # prismatic: direction
    assert P.display_unit(Parameter("q3", "twist", "wz").to_dict(), kinds)[1] == "1e-3"


# ----------------------------------------------------------------------------- report
def test_report_sections_numbers_and_no_urls(small, robot, tmp_path):
    out = tmp_path / "rep"
    path = write_report(small["cal"], data=small["valid"], out_dir=out, truth=small["truth"])
    assert path == out / "report.html"
    text = path.read_text(encoding="utf-8")
    for sid in SECTIONS:
        assert f'<section id="{sid}">' in text, sid
    for words in ("Before / after calibration", "RMS position (mm)", "Max. orientation (deg)", "unidentifiable",
                  "O1", "O5", "condition number", "true error", "identifiable", "sha256", "created",
                  "No pose was rejected", "40 generations"):
        assert words in text, words
    assert text.count("data:image/png;base64,") == 9       # per-pose x3, histograms, compensation, params, 95 % radius map, sv, convergence
    assert '<iframe src="view.html"' in text and (out / "view.html").is_file()
    assert not URL.search(text), URL.search(text)
    assert "<script" not in text.lower() and "<link" not in text.lower()
    view = (out / "view.html").read_text(encoding="utf-8")
    assert not re.search(r"<(?:script|link|img|iframe)[^>]+(?:src|href)\s*=", view, re.IGNORECASE)
    # the table shows validate.before_after of the nominal and the calibrated robots on the data
    data = _read(small["valid"], robot)
    ba = before_after(robot.geometry, load_calibration(small["cal"]).geometry, data)
    row = re.search(r"<td class=\"l\">RMS position \(mm\)</td><td>([\d.]+)</td><td>([\d.]+)</td>", text)
    assert row, "RMS position row"
    assert float(row.group(1)) == pytest.approx(ba["before"]["pos_rms_m"] * 1e3, abs=6e-5)
    assert float(row.group(2)) == pytest.approx(ba["after"]["pos_rms_m"] * 1e3, abs=6e-5)
    # provenance: the identification data file and hash
    cal = json.loads(small["cal"].read_text())
    assert cal["provenance"]["sha256"] in text and "identification.csv" in text
    # outputs are not overwritten without force, and untouched by the refusal
    before_bytes = path.read_bytes()
    with pytest.raises(OutputError):
        write_report(small["cal"], data=small["valid"], out_dir=out)
    assert path.read_bytes() == before_bytes
    # an input is never overwritten, even with force
    victim = tmp_path / "in" / "report.html"
    victim.parent.mkdir()
    victim.write_bytes(small["valid"].read_bytes())
    with pytest.raises(OutputError, match="input"):
        write_report(small["cal"], data=victim, out_dir=victim.parent, force=True, view=False)
    assert victim.read_bytes() == small["valid"].read_bytes()


def test_report_without_data_and_posterior(small, tmp_path):
    # the identification data named in the provenance are found (same sha256) and used, labelled as a fit
    text = write_report(small["cal"], out_dir=tmp_path / "a", view=False).read_text()
    assert "identification data" in text and "not a validation" in text
    assert not (tmp_path / "a" / "view.html").exists()
    # ...unless they changed: then no before/after table, but every section is still there; an MCMC
    # posterior in CAL.json is tabulated and its chain file <CAL>.chain.npz plotted
    d = json.loads(small["cal"].read_text())
    d["provenance"]["sha256"] = "0" * 64
    names = [p["name"] for p in d["parameters"] if p["identifiable"]][:3]
    try:
        from iwr_calib.bayes import mcmc
        from iwr_calib import mcmc_plots  # noqa: F401  (another module's; optional here)
    except ImportError:
        mcmc = None
    if mcmc is not None:
        rng = np.random.default_rng(0)
        post = mcmc.Posterior(samples=rng.normal(size=(2, 200, 3)) * 1e-5, names=names,
                              log_post=rng.normal(size=(2, 200)), acceptance_rate=np.array([0.3, 0.3]))
        d["posterior"], d["method"] = post.to_json_dict(), "mcmc"
        post.save(tmp_path / "other.chain.npz")
    other = tmp_path / "other.json"
    other.write_text(json.dumps(d))
    text = write_report(other, out_dir=tmp_path / "b").read_text()
    assert "No data given" in text and "RMS position (mm)" not in text
    for sid in SECTIONS:
        assert f'<section id="{sid}">' in text
    assert (tmp_path / "b" / "view.html").is_file()
    assert not URL.search(text)
    if mcmc is not None:
        sec = text[text.index('<section id="posterior">'):text.index('<section id="view">')]
        assert "R-hat" in sec and "ESS" in sec and names[0] in sec
        assert "Traces" in sec and sec.count("data:image/png;base64,") == 2


# ----------------------------------------------------------------------------- demo
_ROWS = {"RMS position (mm)": ("pos_rms_m", 1e3), "Max. position (mm)": ("pos_max_m", 1e3),
         "RMS orientation (deg)": ("rot_rms_rad", 180 / math.pi),
         "Max. orientation (deg)": ("rot_max_rad", 180 / math.pi),
         "RMS leg error (mm)": ("legs_rms_m", 1e3), "Max. leg error (mm)": ("legs_max_m", 1e3)}


def _parse_table(block: str) -> dict:
    out = {}
    for line in block.splitlines():
        for label, (key, f) in _ROWS.items():
            if line.startswith(label):
                b, a = line[len(label):].split()[:2]
                out[key] = (float(b) / f, float(a) / f)
    assert len(out) == 6, block
    return out


def test_demo_end_to_end(robot, tmp_path, capsys):
    out = tmp_path / "out"
    assert run_demo(out_dir=out, seed=0, quick=True) == 0
    printed = capsys.readouterr().out
    for name in ("identification.csv", "validation.csv", "truth.json", "cal.json", "cal_full.json", "report.html",
                 "view.html"):
        assert (out / name).is_file(), name
        assert str(out / name) in printed
    assert "0.3604" in printed and "0.000248" in printed and "thesis" in printed   # Table 9 next to ours
    assert re.search(r"whole demo [\d.]+ s", printed) and " h for 25 poses" in printed
    true_block = printed.split("against the TRUE poses")[1].split("against the MEASURED poses")[0]
    meas_block = printed.split("against the MEASURED poses")[1].split("after calibration, both models")[0]
    t_true, t_meas = _parse_table(true_block), _parse_table(meas_block)
    # the printed numbers are validate.before_after on the files the demo wrote
    data = _read(out / "validation.csv", robot)
    geom = load_calibration(out / "cal.json").geometry
    truth = json.loads((out / "truth.json").read_text())
    T_true = np.array([se3.pose_from_position_quat(np.array(p["xyz"]), np.array(p["quat"]))
                       for p in truth["validation_true_poses"]])
    for table, ba in ((t_true, before_after(robot.geometry, geom, data, reference=T_true)),
                      (t_meas, before_after(robot.geometry, geom, data))):
        for key, (b, a) in table.items():
            tol = 6e-8 if key.endswith("_m") else 1e-7 * math.pi / 180 * 100
            assert b == pytest.approx(ba["before"][key], abs=tol), key
            assert a == pytest.approx(ba["after"][key], abs=tol), key
        assert ba["after"]["pos_rms_m"] < ba["before"]["pos_rms_m"] / 100
        assert ba["after"]["rot_rms_rad"] < ba["before"]["rot_rms_rad"] / 100
    assert t_true["pos_rms_m"][1] < 2e-5          # at the tracker's noise level (3 um per axis)
    # no overwriting without force: refused before anything is written
    stamps = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    with pytest.raises(OutputError):
        run_demo(out_dir=out, seed=0, quick=True, force=False)
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == stamps
