"""``iwr-calib demo``: the thesis' POE calibration experiment (Ch. 4.3), simulated end to end.

:func:`run_demo` simulates the robot ``iwr`` made "true" by the thesis' preset errors of
Tables 7/8 (model ``poe60``, 60 parameters), measured by a laser tracker (0.003 mm, 3e-6 rad per
axis) at 50 random identification poses and 25 validation poses (seeded); writes the simulated
measurements as CSV files; calibrates with Levenberg-Marquardt (model ``poe60`` as the thesis,
and the ``full`` model for comparison); validates on the 25 held-out poses against the true
poses (as the thesis' Table 9) and against the measured ones; prints the before/after table
next to Table 9 and the time it took next to the thesis' hours of differential evolution; and
writes CAL.json files, the HTML report and the meshcat view.  Progress goes to stderr, results
to stdout.

Files written into ``out_dir``: ``identification.csv``, ``validation.csv`` (SI),
``truth.json`` (true parameters and validation poses, the format of ``iwr-calib simulate``, plus
each parameter's ``equivalent`` value: what an exact calibration finds, i.e. the truth moved
along the unidentifiable directions so that the parameters held at nominal are zero),
``cal.json`` (poe60), ``cal_full.json`` (full), ``report.html`` and ``view.html``.

The simulated measurement frame is the robot base frame S (as in the thesis), so the poe60 fit
is made without base registration and its parameters compare one by one with the truth; the
``full`` model identifies the base like it would for real data.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["run_demo", "limit_blas_threads", "THESIS_TABLE9", "THESIS_TIME"]

#: Thesis Table 9 (25 validation poses, POE model, DE): (before, after) as printed, mm and deg.
THESIS_TABLE9 = {"pos_rms_m": ("0.3604", "0.001"), "pos_max_m": ("3.797", "0.0098"),
                 "rot_rms_rad": ("0.0316", "0.000248"), "rot_max_rad": ("0.4778", "0.0024")}
#: Thesis Ch. 4.3 / Figure 19: CPU time of the DE identification at generation 6000.
THESIS_TIME = {25: 7.3 * 3600.0, 100: 29.0 * 3600.0}

_BLAS_SETTERS = (("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
                 ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
                 ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
                 ("openblas_set_num_threads", "openblas_get_num_threads"))


@contextlib.contextmanager
def limit_blas_threads(n: int = 1):
    """Run the block with the loaded OpenBLAS libraries limited to ``n`` threads.

    The calibration's matrices are small (a few hundred rows); OpenBLAS' threads cost far more
    than they give, and on a busy machine they thrash (an SVD of 300 x 54 takes 0.3 s instead
    of 3 ms).  Best effort: a no-op where the libraries cannot be found (not Linux, MKL...).
    """
    restore = []
    try:
        with open("/proc/self/maps") as fh:
            paths = sorted({line.split()[-1] for line in fh if "openblas" in line.lower() and "/" in line})
    except OSError:
        paths = []
    for p in paths:
        try:
            lib = ctypes.CDLL(p)
        except OSError:
            continue
        for set_name, get_name in _BLAS_SETTERS:
            if hasattr(lib, set_name) and hasattr(lib, get_name):
                setter, getter = getattr(lib, set_name), getattr(lib, get_name)
                setter.argtypes = [ctypes.c_int]
                getter.restype = ctypes.c_int
                restore.append((setter, int(getter())))
                setter(int(n))
                break
    try:
        yield
    finally:
        for setter, old in restore:
            setter(old)


class _Log:
    """Progress lines on stderr with the elapsed time."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def __call__(self, msg: str) -> None:
        sys.stderr.write(f"demo [{time.perf_counter() - self.t0:5.1f} s] {msg}\n")
        sys.stderr.flush()


def _hours(seconds: float) -> str:
    return f"{seconds / 3600:.3g} h"


def _read_csv(path: Path, robot):
    from iwr_calib.measure.csvio import read_measurements
    from iwr_calib.calibrate.objectives import Dataset

    return Dataset.from_measurements(read_measurements(path, ranges=robot.ranges))


def _equivalent_truth(robot, ex, noise) -> np.ndarray:
    """The truth in the calibration's own terms: the poe60 parameters an exact calibration finds
    (LM on the noise-free identification poses), i.e. the true errors moved along the
    unidentifiable directions so that the parameters held at nominal are zero."""
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.calibrate.objectives import Dataset

    exact = Dataset(q=ex.identification.q, legs=ex.identification.legs, T_M_T=ex.identification_truth)
    return calibrate(robot, exact, model=ex.model.name, method="lm", noise=noise, register=False,
                     reject_outliers=False).theta


def _model_line(name: str, cal, seconds: float) -> str:
    ident, fit = cal.identifiability, cal.fit
    res = f"leg residuals rms {fit['legs_rms_m'] * 1e3:.4f} mm" if "legs_rms_m" in fit else \
        f"position residuals rms {fit.get('pos_rms_m', float('nan')) * 1e3:.4f} mm"
    return (f"  {name:6s} LM, {cal.objective} objective: {ident.rank} of {ident.n_parameters} parameters identifiable, "
            f"{fit['n_used']}/{fit['n_poses']} poses used, {res}, reduced chi2 {fit['reduced_chi2']:.3f}, "
            f"{seconds:.2f} s")


def _compare_table(rows) -> str:
    head = (f"  {'model':8s} {'params':>6s} {'ident.':>6s} {'RMS pos (mm)':>13s} {'max pos (mm)':>13s} "
            f"{'RMS rot (deg)':>14s} {'max rot (deg)':>14s} {'RMS leg (mm)':>13s}")
    lines = [head]
    for name, cal, a in rows:
        lines.append(f"  {name:8s} {cal.identifiability.n_parameters:6d} {cal.identifiability.rank:6d} "
                     f"{a['pos_rms_m'] * 1e3:13.5f} {a['pos_max_m'] * 1e3:13.5f} "
                     f"{math.degrees(a['rot_rms_rad']):14.6f} {math.degrees(a['rot_max_rad']):14.6f} "
                     f"{a['legs_rms_m'] * 1e3:13.5f}")
    return "\n".join(lines)


def run_demo(out_dir="out", seed: int = 0, force: bool = True, quick: bool = False) -> int:
    """Run the demo into ``out_dir`` (see the module docstring); returns 0.

    ``quick`` shrinks the experiment (25 identification, 10 validation poses) for tests.
    Existing outputs are replaced only with ``force`` (the CLI passes True); otherwise an
    :class:`~iwr_calib.errors.OutputError` is raised before anything is written.
    """
    from iwr_calib.calibrate.calfile import save_calibration
    from iwr_calib.present.tables import format_before_after
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.calibrate.objectives import LASER_TRACKER
    from iwr_calib.present.report import REPORT_NAME, VIEW_NAME, write_report
    from iwr_calib.model.robot import load_robot
    from iwr_calib.iwr.simulation import simulate, truth_dict, write_dataset
    from iwr_calib.calibrate.validate import before_after

    t_start = time.perf_counter()
    log = _Log()
    n_id, n_val = (25, 10) if quick else (50, 25)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        from iwr_calib.errors import OutputError

        raise OutputError(f"{out}: the demo's output must be a directory, and this is a file")
    files = {"identification": out / "identification.csv", "validation": out / "validation.csv",
             "truth": out / "truth.json", "cal": out / "cal.json", "cal_full": out / "cal_full.json",
             "report": out / REPORT_NAME, "view": out / VIEW_NAME}
    for f in files.values():
        check_output_path(f, force=force)
    noise = LASER_TRACKER
    timing = {}
    with limit_blas_threads(1):
        log("loading the robot 'iwr' (embedded default geometry)")
        robot = load_robot("iwr")
        log(f"simulating the thesis' POE experiment: preset errors of Tables 7/8 (poe60), laser-tracker noise, "
            f"{n_id} + {n_val} poses, seed {seed}")
        t = time.perf_counter()
        ex = simulate(robot, model="poe60", errors="thesis", n_identification=n_id, n_validation=n_val,
                      noise=noise, seed=seed)
        write_dataset(files["identification"], ex.identification, force=force)
        write_dataset(files["validation"], ex.validation, force=force)
        data_id = _read_csv(files["identification"], robot)
        data_va = _read_csv(files["validation"], robot)
        timing["simulate"] = time.perf_counter() - t

        log(f"calibrating model poe60 (LM, {n_id} poses)")
        t = time.perf_counter()
        cal = calibrate(robot, data_id, model="poe60", method="lm", noise=noise, register=False)
        timing["poe60"] = time.perf_counter() - t
        log(f"calibrating model full (LM, {n_id} poses)")
        t = time.perf_counter()
        cal_full = calibrate(robot, data_id, model="full", method="lm", noise=noise)
        timing["full"] = time.perf_counter() - t

        log(f"validating on the {n_val} held-out poses")
        truth_T = ex.validation_truth
        ba_true = before_after(robot.geometry, cal.geometry, data_va, reference=truth_T)
        ba_meas = before_after(robot.geometry, cal.geometry, data_va)
        ba_full_true = before_after(robot.geometry, cal_full.geometry, data_va, reference=truth_T)
        ba_full_meas = before_after(robot.geometry, cal_full.geometry, data_va)
        ba_raw = before_after(robot.geometry, None, data_va, register=False, reference=truth_T)

        log("writing truth.json (with the exact-calibration equivalent of the truth), cal.json, cal_full.json")
        demo_prov = {"seed": seed, "command": f"iwr-calib demo --out {out_dir} --seed {seed}"
                     + (" --quick" if quick else ""),
                     "demo": {"experiment": "thesis Ch. 4.3 POE, preset errors Tables 7/8",
                              "truth": files["truth"].name,
                              "validation": files["validation"].name}}
        equivalent = _equivalent_truth(robot, ex, noise)
        atomic_write_text(files["truth"], json.dumps(truth_dict(robot, ex, errors="thesis", seed=seed,
                                                                equivalent=equivalent), indent=1)
                          + "\n", force=force)
        save_calibration(cal, files["cal"], force=force, inputs=[files["identification"]], extra_provenance=demo_prov)
        save_calibration(cal_full, files["cal_full"], force=force, inputs=[files["identification"]],
                         extra_provenance=demo_prov)
        log("writing the report and the 3-D view")
        t = time.perf_counter()
        write_report(files["cal"], data=files["validation"], out_dir=out, force=force, truth=files["truth"])
        timing["report"] = time.perf_counter() - t
    total = time.perf_counter() - t_start
    log(f"done in {total:.1f} s")

    p = print
    p("iwr-calib demo: the thesis' POE calibration experiment (Ch. 4.3), simulated")
    p("  robot 'iwr'; true robot = nominal + the thesis' preset errors (Tables 7/8, model poe60, 60 parameters)")
    p(f"  laser tracker {noise.position * 1e3:g} mm / {noise.rotation:g} rad per axis; {n_id} identification + "
      f"{n_val} validation poses; seed {seed}" + ("  [quick]" if quick else ""))
    p("")
    p("calibration (Levenberg-Marquardt):")
    p(_model_line("poe60", cal, timing["poe60"]))
    p(_model_line("full", cal_full, timing["full"]))
    p("")
    p(f"validation of poe60 on the {n_val} held-out poses against the TRUE poses (as thesis Table 9):")
    p(format_before_after(ba_true, THESIS_TABLE9))
    p("")
    p(f"validation of poe60 on the {n_val} held-out poses against the MEASURED poses (tracker noise included):")
    p(format_before_after(ba_meas))
    p("")
    p("after calibration, both models (validation poses; against true / measured):")
    p(_compare_table([("poe60/T", cal, ba_true["after"]), ("poe60/M", cal, ba_meas["after"]),
                      ("full/T", cal_full, ba_full_true["after"]), ("full/M", cal_full, ba_full_meas["after"])]))
    p("")
    b = ba_true["before"]
    p(f"notes: 'before' is the nominal robot with its base registered to the validation data; without the "
      f"registration (the thesis' nominal model) it is RMS {ba_raw['before']['pos_rms_m'] * 1e3:.4f} mm / "
      f"{math.degrees(ba_raw['before']['rot_rms_rad']):.4f} deg.")
    strokes = {k: float(np.ptp(robot.ranges[k])) for k in ("q1", "q2")}
    p(f"  The preset twist errors of Table 7 tilt both prismatic carriage axes (q1 and q2) by 0.02 rad (1.15 deg): "
      f"up to {strokes['q1'] * math.sin(0.02) * 1e3:.0f} mm over q1's {strokes['q1']:g} m stroke and "
      f"{strokes['q2'] * math.sin(0.02) * 1e3:.0f} mm over q2's {strokes['q2']:g} m here; our before RMS "
      f"{b['pos_rms_m'] * 1e3:.3f} mm vs the thesis' 0.3604 mm. The thesis' 'RMS' is no true RMS (a max of "
      f"3.797 mm over 25 poses needs a true RMS of at least {3.797 / math.sqrt(25):.3f} mm; sqrt(sum e^2)/N and "
      f"the mean |e| both fit it) and its errors were tolerance-level, not Table 7's: `iwr-calib thesis` shows "
      f"Table 9 in those statistics and both settings.")
    p(f"  After calibration the error is at the tracker's noise level ({noise.position * 1e3:g} mm per axis), "
      f"as in the thesis.")
    p("")
    fit_time = timing["poe60"]
    p(f"time: poe60 calibration {fit_time:.2f} s, full {timing['full']:.2f} s; the whole demo {total:.1f} s "
      f"(simulation {timing['simulate']:.2f} s, report and 3-D view {timing['report']:.1f} s).")
    p(f"  thesis (DE, Ch. 4.3 / Fig. 19): {_hours(THESIS_TIME[25])} for 25 poses, {_hours(THESIS_TIME[100])} for 100 "
      f"poses at generation 6000 -> about {THESIS_TIME[25] / max(fit_time, 1e-9):,.0f} to "
      f"{THESIS_TIME[100] / max(fit_time, 1e-9):,.0f} times the time of this fit.")
    p("")
    p("wrote:")
    for key in ("identification", "validation", "truth", "cal", "cal_full", "view", "report"):
        p(f"  {files[key]}")
    p(f"open {files['report']} in a browser (the 3-D view {files['view']} is embedded in it).")
    return 0
