"""The ``iwr-calib`` command line.

Commands (names and options are a contract): ``show``, ``simulate``, ``calibrate``,
``predict``, ``validate``, ``identifiability``, ``export``, ``report``, ``solidworks``, ``demo``.

Exit status
-----------
* 0: success;
* 2: a user mistake (a bad file, option or data set): one line ``iwr-calib: error: ...`` on
  stderr that names the file and, for data files, the row and column (``--debug`` shows the
  traceback);
* 3: ``predict`` wrote its output, but the loops of some rows could not be closed (each such row
  is reported on stderr and its pose cells are left empty);
* 1: an internal error (a bug): one line, ``--debug`` shows the traceback;
* 130: interrupted.

Files
-----
Outputs are written atomically (a temporary file in the same directory, then a rename), never
over an input (not even with ``--force``: the data, the ``--calibration`` and the ``--robot``
config count as inputs), and over an existing file only with ``--force``.  Every output of a
command is checked before anything is computed or written.  Input CSV files are SI (m, rad)
unless ``--units mm-deg``; outputs are always SI.

``--robot`` defaults to the robot config stored in ``--calibration`` when one is given (else
``iwr``); an explicit ``--robot`` must be the config the calibration was made for.
"""

from __future__ import annotations

import os

# The fits are many small dense problems: BLAS threads only contend with each other (and with
# DE worker processes).  Users may still set the variable themselves.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import csv  # noqa: E402
import importlib.util  # noqa: E402
import io as _stdio  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from iwr_calib.errors import ClosureError, ConfigError, DataError, InputError, OutputError, UserError  # noqa: E402

NOISE_HELP = ("measurement noise: 'laser-tracker' (0.003 mm, 3e-6 rad), 'none', or SIGMA[,SIGMA_ROT[,SIGMA_LEG]] "
              "(position in m, rotation in rad, leg in m; SIGMA alone sets all three; for simulate, "
              "an explicit SIGMA_LEG also adds noise to the leg readings)")

#: At most this many per-row warnings are printed for one problem (then a count).
MAX_ROW_WARNINGS = 20

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


# ----------------------------------------------------------------------------- helpers
class Progress:
    """A one-line progress indicator on stderr (rewritten in place on a terminal)."""

    def __init__(self, label: str, enabled: bool = True):
        self.label, self.enabled = label, enabled
        self.tty = sys.stderr.isatty()
        self.last = -1.0
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, value: float | None = None) -> None:
        if not self.enabled or total <= 0:
            return
        frac = min(done / total, 1.0)
        if not self.tty and frac - self.last < 0.1 and done < total:
            return
        self.last = frac
        extra = f"  best {value:.4g}" if value is not None else ""
        msg = f"{self.label}: {done}/{total} ({100 * frac:.0f}%){extra}  {time.perf_counter() - self.t0:.1f} s"
        sys.stderr.write(("\r" + msg) if self.tty else (msg + "\n"))
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and self.tty and self.last >= 0:
            sys.stderr.write("\n")


def warn(message: str) -> None:
    """One warning line on stderr."""
    print(f"iwr-calib: warning: {message}", file=sys.stderr)


def warn_rows(source, rows, what: str) -> None:
    """One warning per data row (1-based file rows), at most :data:`MAX_ROW_WARNINGS`."""
    rows = [int(r) for r in rows]
    for r in rows[:MAX_ROW_WARNINGS]:
        warn(f"{source}: row {r}: {what}")
    if len(rows) > MAX_ROW_WARNINGS:
        warn(f"{source}: ... and {len(rows) - MAX_ROW_WARNINGS} more rows ({len(rows)} in all): {what}")


def parse_noise(text: str | None, allow_none: bool = True):
    """``--noise``: ``laser-tracker``, ``none`` (simulation only) or SIGMA[,SIGMA_ROT[,SIGMA_LEG]].

    With ``allow_none=False`` (a stated uncertainty for a fit) every sigma must be positive.
    """
    from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise

    if text is None or text == "laser-tracker":
        return LASER_TRACKER
    if text == "none":
        if not allow_none:
            raise UserError("--noise none is not a measurement uncertainty; give SIGMA (m) or laser-tracker")
        return None
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"--noise {text!r}: {NOISE_HELP}") from None
    if not 1 <= len(parts) <= 3 or any(not np.isfinite(p) or p < 0 for p in parts):
        raise UserError(f"--noise {text!r}: {NOISE_HELP}")
    if any(p >= 0.1 for p in parts):
        raise UserError(f"--noise {text!r}: sigmas are in m and rad (0.003 mm is 3e-6); {max(parts):g} is not "
                        "a plausible measurement uncertainty")
    if not allow_none and any(p == 0 for p in parts):
        raise UserError(f"--noise {text!r}: a stated measurement uncertainty must be positive (e.g. 3e-6)")
    pos = parts[0]
    rot = parts[1] if len(parts) > 1 else pos
    leg = parts[2] if len(parts) > 2 else pos
    if pos == 0 and rot == 0 and leg == 0:
        return None
    return Noise(leg=leg or 1e-12, position=pos or 1e-12, rotation=rot or 1e-12)


_ROWS_IN_MESSAGE = re.compile(r"(;\s*row\(s\) [0-9, .]+ are not| at row\(s\) [0-9, .]+)")


def _wire_row_error(path, meas) -> None:
    """Raise an InputError naming the first data row whose wire lengths give no pose."""
    from iwr_calib.measure.wires import load_wire_system, pose_from_wires

    ws = load_wire_system()
    for j in range(meas.n):
        try:
            pose_from_wires(ws, meas.wires[j])
        except DataError as err:
            reason = _ROWS_IN_MESSAGE.sub("", str(err)).strip()
            raise InputError(f"{path}: row {int(meas.rows[j])}, columns r1..r6: no tool pose from these wire "
                             f"lengths: {reason}") from None


def load_dataset(path: str, robot, units: str = "si", need_pose: bool = False):
    """Read a measurement CSV into a :class:`~iwr_calib.calibrate.objectives.Dataset`.

    Readings are checked against the robot's joint ranges and leg stroke; wire lengths are turned
    into poses (a row that gives none is an error naming that row).
    """
    from iwr_calib.measure.csvio import read_measurements
    from iwr_calib.calibrate.objectives import Dataset

    meas = read_measurements(path, units=units, ranges=robot.ranges)
    try:
        data = Dataset.from_measurements(meas)
    except DataError:
        if meas.has_wires:
            _wire_row_error(path, meas)
        raise
    if need_pose and not (data.has_pose or data.has_position):
        raise InputError(f"{path}: header: no measured tool pose (x,y,z[,qx,qy,qz,qw]) or wire lengths (r1..r6)")
    return data


def _load_calibration(args):
    path = getattr(args, "calibration", None)
    if not path:
        return None
    from iwr_calib.calibrate.calfile import load_calibration

    return load_calibration(path)


def _robot(args, cal=None):
    """The robot of ``--robot`` (default: the calibration's own config, else ``iwr``)."""
    from iwr_calib.model.robot import load_robot, load_robot_from_dict

    if getattr(args, "robot", None) is None and cal is not None:
        return load_robot_from_dict(cal.robot_config, source=f"{cal.path}: robot_config")
    robot = load_robot(getattr(args, "robot", None) or "iwr")
    if cal is not None and cal.robot_config.get("name") != robot.name:
        raise ConfigError(f"{cal.path}: the calibration was made for robot config "
                          f"{cal.robot_config.get('name')!r}, not {robot.name!r} (--robot {args.robot}); "
                          "leave out --robot to use the calibration's own")
    return robot


def _inputs(robot=None, *paths) -> list:
    """Input files an output must never replace."""
    out = [p for p in paths if p]
    path = getattr(robot, "config_path", None)
    if path is not None and Path(path).is_file():
        out.append(path)
    return out


def _out_file(path: str, option: str = "--out") -> str:
    if not str(path).strip():
        raise OutputError(f"{option}: empty path")
    return path


@contextlib.contextmanager
def _about(path):
    """Name the data file in the messages of errors about what its data cannot support."""
    try:
        yield
    except (DataError, ClosureError) as err:
        msg = str(err).strip()
        if str(path) in msg:
            raise
        raise type(err)(f"{path}: {msg}") from None


def _require(module: str, what: str) -> None:
    if importlib.util.find_spec(f"iwr_calib.{module}") is None:
        raise UserError(f"{what} is not available in this installation (module iwr_calib.{module} is missing)")


def _mm(x):
    return "-" if x is None else f"{x * 1e3:.4f}"


def _deg(x):
    return "-" if x is None else f"{np.degrees(x):.5f}"


def format_before_after(ba: dict, thesis: dict | None = None) -> str:
    """A Table 9-style text table (mm and degrees), optionally with the thesis' numbers."""
    rows = [("RMS position (mm)", "pos_rms_m", _mm), ("Max. position (mm)", "pos_max_m", _mm),
            ("RMS orientation (deg)", "rot_rms_rad", _deg), ("Max. orientation (deg)", "rot_max_rad", _deg),
            ("RMS leg error (mm)", "legs_rms_m", _mm), ("Max. leg error (mm)", "legs_max_m", _mm)]
    head = f"{'':24s} {'before':>12s} {'after':>12s}"
    if thesis:
        head += f" {'thesis before':>14s} {'thesis after':>13s}"
    lines = [head]
    for label, key, fmt in rows:
        b = ba["before"].get(key) if ba.get("before") else None
        a = ba["after"].get(key) if ba.get("after") else None
        line = f"{label:24s} {fmt(b):>12s} {fmt(a):>12s}"
        if thesis:
            tb, ta = thesis.get(key, (None, None))
            line += f" {tb if tb is not None else '-':>14} {ta if ta is not None else '-':>13}"
        lines.append(line)
    return "\n".join(lines)


def _cell(v) -> str:
    """CSV text of a value: shortest exact repr for floats, empty for a missing (nan) value."""
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if np.isfinite(v) else ""
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return str(v)


# ----------------------------------------------------------------------------- commands
def cmd_show(args) -> int:
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.present.view import robot_scene

    robot = _robot(args)
    readings = None
    if args.readings:
        try:
            readings = [float(x) for x in args.readings.split(",")]
        except ValueError:
            raise UserError("--readings takes 10 comma-separated numbers q1..q4,l1..l6 (m, rad)") from None
        if len(readings) != 10:
            raise UserError(f"--readings takes 10 numbers q1..q4,l1..l6, got {len(readings)}")
        if not all(np.isfinite(readings)):
            raise UserError("--readings: every reading must be a finite number (m, rad)")
    out = _out_file(args.out)
    check_output_path(out, inputs=_inputs(robot), force=args.force)
    scene = robot_scene(robot, [np.array(readings) if readings else robot.home_readings()])
    path = atomic_write_text(out, scene.static_html(), force=args.force, inputs=_inputs(robot))
    print(f"wrote {path}")
    return 0


def cmd_simulate(args) -> int:
    from iwr_calib.measure import simulate as S
    from iwr_calib.files import atomic_write_text, check_output_path

    robot = _robot(args)
    noise = parse_noise(args.noise)
    thesis_model = "dh54" if "dh" in robot.config["carriage"] else "poe60"
    model = args.model or (thesis_model if args.errors == "thesis" else "full")
    if args.errors == "thesis" and model == "full":
        raise UserError("--errors thesis: the thesis' preset errors exist for its models only; "
                        "use --model dh54, dh36 (with a DH config such as --robot thesis_dh) or poe60")
    out = Path(_out_file(args.out))
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory (--out names the output directory)")
    files = [out / "identification.csv", out / "validation.csv", out / "truth.json"]
    inputs = _inputs(robot)
    for f in files:
        check_output_path(f, inputs=inputs, force=args.force)
    # SIGMA,SIGMA_ROT,SIGMA_LEG: the third number also perturbs the simulated leg readings
    leg_noise = noise.leg if (noise is not None and args.noise and args.noise.count(",") == 2) else 0.0
    ex = S.simulate(robot, model=model, errors=args.errors, n_identification=args.poses,
                    n_validation=args.validation_poses, noise=noise, seed=args.seed, leg_noise=leg_noise)

    S.write_dataset(files[0], ex.identification, force=args.force, inputs=inputs)
    S.write_dataset(files[1], ex.validation, force=args.force, inputs=inputs)
    truth = S.truth_dict(robot, ex, errors=args.errors, seed=args.seed)
    atomic_write_text(files[2], json.dumps(truth, indent=1) + "\n", force=args.force, inputs=inputs)
    print(f"simulated {args.poses} identification + {args.validation_poses} validation poses of '{robot.name}' "
          f"(model {model}, errors {args.errors}, noise {args.noise or 'laser-tracker'}, seed {args.seed})")
    for f in files:
        print(f"  wrote {f}")
    return 0


def cmd_calibrate(args) -> int:
    from iwr_calib.calibrate.calfile import save_calibration
    from iwr_calib.calibrate.identify import DEOptions, calibrate
    from iwr_calib.files import check_output_path

    method = args.method
    if method == "mcmc":
        _require("bayes", "--method mcmc")
    robot = _robot(args)
    out = _out_file(args.out)
    inputs = _inputs(robot, args.data)
    check_output_path(out, inputs=inputs, force=args.force)
    out_chain = Path(out).with_suffix(".chain.npz")
    if method == "mcmc":
        check_output_path(out_chain, inputs=inputs, force=args.force)
    noise = parse_noise(args.noise, allow_none=False)
    data = load_dataset(args.data, robot, args.units, need_pose=True)
    de = DEOptions.thesis() if args.de_preset == "thesis" else DEOptions()
    de.seed = args.seed
    if args.generations:
        de.maxiter = args.generations
    de.workers = args.workers
    progress = Progress("differential evolution", enabled=not args.quiet)
    base_method = "lm" if method == "mcmc" else method
    try:
        with _about(args.data):
            cal = calibrate(robot, data, model=args.model, objective=args.objective, method=base_method,
                            noise=noise, loss=args.loss, reject_outliers=not args.keep_outliers, de=de,
                            progress=progress)
    finally:
        progress.close()
    extra = {"seed": args.seed, "command": " ".join(["iwr-calib"] + list(getattr(args, "argv", sys.argv[1:])))}
    if method == "mcmc":
        from iwr_calib.bayes.pipeline import run_mcmc

        prog = Progress("mcmc", enabled=not args.quiet)
        try:
            cal = run_mcmc(robot, data, cal, n_samples=args.samples, n_chains=args.chains, seed=args.seed,
                           progress=prog, chain_path=out_chain, force=args.force)
        finally:
            prog.close()
        cal.method = "mcmc"
    with _about(args.data):
        _check_converged(cal)
    fit = cal.fit
    if fit.get("unclosed_rows"):
        warn_rows(args.data, fit["unclosed_rows"], "loops could not be closed (outside the workspace or at a "
                  "singularity?); pose left out of the calibration")
    path = save_calibration(cal, out, force=args.force, inputs=inputs, extra_provenance=extra)
    ident = cal.identifiability
    print(f"calibrated '{robot.name}' with model {cal.model} ({cal.objective} objective, {cal.method}): "
          f"{len(ident.identifiable)} of {ident.n_parameters} parameters identifiable, "
          f"{fit['n_used']}/{fit['n_poses']} poses used")
    if "legs_rms_m" in fit:
        print(f"  leg residuals: rms {fit['legs_rms_m'] * 1e3:.4f} mm, max {fit['legs_max_m'] * 1e3:.4f} mm")
    if "pos_rms_m" in fit:
        print(f"  position residuals: rms {fit['pos_rms_m'] * 1e3:.4f} mm")
    b = cal.geometry.base
    print(f"  base (S in M): xyz {np.round(b[:3, 3] * 1e3, 4).tolist()} mm")
    for o in cal.outliers:
        worst = max(abs(x) for x in o["residuals"][:3]) if cal.objective == "forward" else \
            max(abs(x) for x in o["residuals"])
        state = "excluded" if o.get("rejected", True) else "flagged, kept (--keep-outliers)"
        print(f"  outlier: data row {o['row']} (score {o['score']:.1f} robust sigmas, largest residual "
              f"{worst * 1e3:.4f} mm) {state}")
    idle = [f"q{k + 1}" for k in range(4) if np.ptp(data.q[:, k]) == 0]
    if idle:
        print(f"  joints never moved in these data: {', '.join(idle)}")
    if ident.dropped:
        print(f"  {len(ident.dropped)} unidentifiable direction(s) held at nominal (listed under 'unidentifiable' "
              f"in {path.name}; 'iwr-calib identifiability' explains them)")
    print(f"wrote {path}")
    return 0


#: A fitted error beyond these (m, rad) is a diverged fit, not a robot's manufacturing error.
_MAX_ERROR = {"m": 0.1, "rad": 0.5}


def _check_converged(cal) -> None:
    """Refuse to save a calibration whose parameters ran away (a gross error in the data)."""
    kept = [o["row"] for o in cal.outliers if not o.get("rejected", True)]
    hint = (f"; rows {', '.join(map(str, kept[:10]))}{' ...' if len(kept) > 10 else ''} look like outliers and "
            "were kept (--keep-outliers)") if kept else ""
    for p, v in zip(cal.parameters, cal.theta):
        limit = _MAX_ERROR.get(p.unit)
        if limit is not None and not abs(v) <= limit:
            raise DataError(f"the fit diverged: {p.name} ({p.describe()}) moved {v:.4g} {p.unit} from nominal; "
                            f"check the data for gross errors, the units (--units) and the robot (--robot){hint}")


def _write_predictions(path, meas, pos, quat, force, inputs):
    from iwr_calib.files import atomic_write_text

    cols = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6", "x", "y", "z", "qx", "qy", "qz", "qw"]
    extra = list(meas.extra.items())
    buf = _stdio.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols + [name for name, _ in extra])
    for j in range(meas.n):
        vals = list(meas.q[j]) + list(meas.legs[j]) + list(pos[j]) + list(quat[j])
        writer.writerow([_cell(v) for v in vals] + [_cell(col[j]) for _, col in extra])
    return atomic_write_text(path, buf.getvalue(), force=force, inputs=inputs)


def cmd_predict(args) -> int:
    from iwr_calib.model import kinematics as K
    from iwr_calib.model import se3
    from iwr_calib.measure.csvio import read_measurements
    from iwr_calib.files import check_output_path

    cal = _load_calibration(args)
    robot = _robot(args, cal)
    out = _out_file(args.out)
    inputs = _inputs(robot, args.input, args.calibration)
    check_output_path(out, inputs=inputs, force=args.force)
    meas = read_measurements(args.input, units=args.units, ranges=robot.ranges)
    geom = cal.geometry if cal is not None else robot.geometry
    fk = K.tool_poses(geom, meas.q, meas.legs, raise_on_failure=False)
    bad = np.nonzero(~fk.converged)[0]
    warn_rows(args.input, meas.rows[bad], "loops could not be closed (outside the workspace or at a singularity?); "
              "pose written as empty cells")
    pos = fk.T_M_T[:, :3, 3].copy()
    quat = se3.matrix_to_quat(fk.T_M_T[:, :3, :3])
    pos[bad] = np.nan
    quat[bad] = np.nan
    _write_predictions(out, meas, pos, quat, args.force, inputs)
    print(f"predicted {meas.n - len(bad)} of {meas.n} tool poses (SI: m, quaternion xyzw) -> {out}")
    return 0 if not len(bad) else 3


def cmd_validate(args) -> int:
    from iwr_calib.calibrate.registration import register_base
    from iwr_calib.calibrate.validate import pose_errors, summarize

    cal = _load_calibration(args)
    robot = _robot(args, cal)
    data = load_dataset(args.data, robot, args.units, need_pose=True)
    with _about(args.data):
        g0 = robot.geometry.copy(base=register_base(robot.geometry, data.q, data.legs, data.position))
    stages = [("before", g0)] + ([("after", cal.geometry)] if cal is not None else [])
    ba: dict = {"before": None, "after": None}
    unclosed: dict = {"before": [], "after": None}
    for stage, geom in stages:
        err = pose_errors(geom, data)
        ba[stage] = summarize(err)
        unclosed[stage] = [int(r) for r in data.rows[~err["converged"]]]
        which = "the nominal robot" if stage == "before" else "the calibrated robot"
        warn_rows(args.data, unclosed[stage], f"loops could not be closed with {which} (outside the workspace "
                  "or at a singularity?); pose left out of the statistics")
    if args.json:
        print(json.dumps(dict(ba, unclosed_rows=unclosed), indent=1))
    else:
        print(f"validation on {data.n} poses of {args.data} (before: nominal '{robot.name}' with the base registered)")
        print(format_before_after(ba))
    return 0


def cmd_identifiability(args) -> int:
    from iwr_calib.calibrate.identify import analyse_data

    robot = _robot(args)
    data = load_dataset(args.data, robot, args.units, need_pose=True)
    noise = parse_noise(args.noise, allow_none=False)
    with _about(args.data):
        ident, kind, unclosed = analyse_data(robot, data, model=args.model, objective=args.objective, noise=noise)
    warn_rows(args.data, unclosed, "loops could not be closed (outside the workspace or at a singularity?); "
              "pose left out of the analysis")
    used = ~np.isin(data.rows, unclosed)
    idle = [f"q{k + 1}" for k in range(4) if np.ptp(data.q[used, k]) == 0]
    d = ident.to_dict()
    d["model"] = args.model
    d["objective"] = kind
    d["n_poses"] = data.n - len(unclosed)
    d["joints_never_moved"] = idle
    d["unclosed_rows"] = unclosed
    if args.json:
        if not args.singular_values:
            d.pop("singular_values", None)
        print(json.dumps(d, indent=1))
        return 0
    print(f"model {args.model}, {kind} objective, {data.n - len(unclosed)} poses: rank {ident.rank} of {ident.n_parameters} "
          f"(condition number {ident.condition_number:.3g})")
    if idle:
        print(f"joints never moved in these data: {', '.join(idle)}")
    obs = ident.observability
    print("observability: " + ", ".join(f"{k} = {v:.3g}" for k, v in obs.items()))
    if ident.dropped:
        print(f"{len(ident.dropped)} unidentifiable direction(s):")
        for s in ident.descriptions():
            print(f"  - {s}")
    return 0


def cmd_export(args) -> int:
    from iwr_calib.calibrate.calfile import load_calibration
    from iwr_calib.deploy.export import export_robot
    from iwr_calib.files import check_output_path

    cal = load_calibration(args.calibration)
    if args.name is not None:
        name = args.name
        if not _NAME.fullmatch(name):
            raise UserError(f"--name {name!r}: give a plain file name stem (letters, digits, '_', '-', '.'; "
                            "no directory)")
    else:
        name = re.sub(r"[^A-Za-z0-9_.-]", "_", str(cal.data.get("geometry", {}).get("name") or "iwr_calibrated"))
        name = name.lstrip("._-") or "iwr_calibrated"
    out = Path(_out_file(args.out))
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory (--out names the output directory)")
    for suffix in (".yaml", ".urdf"):
        check_output_path(out / f"{name}{suffix}", inputs=[args.calibration], force=args.force)
    header = (f"Calibrated IWR geometry exported by iwr-calib from {cal.path.name}\n"
              f"model {cal.data.get('model')}, method {cal.data.get('method')}; SI units; load with "
              f"iwr_calib.load_robot(path)")
    y, u = export_robot(cal.geometry, cal.robot_config, out, name, header=header, force=args.force,
                        inputs=[args.calibration])
    print(f"wrote {y}\nwrote {u}")
    return 0


def cmd_report(args) -> int:
    _require("present.report", "the report command")
    from iwr_calib.present.report import write_report

    out = write_report(args.calibration, data=args.data, out_dir=_out_file(args.out), force=args.force,
                       units=args.units)
    print(f"wrote {out}")
    return 0


def cmd_solidworks(args) -> int:
    _require("thesis.solidworks", "the solidworks command")
    from iwr_calib.thesis.solidworks import run_solidworks

    return run_solidworks(data=args.data, out_dir=_out_file(args.out), model=args.model, force=args.force,
                          as_json=args.json)


def cmd_demo(args) -> int:
    _require("thesis.demo", "the demo command")
    from iwr_calib.thesis.demo import run_demo

    return run_demo(out_dir=_out_file(args.out), seed=args.seed, force=args.force, quick=args.quick)


# ----------------------------------------------------------------------------- parser
class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit status 2)."""

    def error(self, message: str):
        self.exit(2, f"iwr-calib: error: {message} (see '{self.prog} --help')\n")


def _count(low: int, what: str = "number"):
    """argparse type: an integer >= ``low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole {what}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is below the minimum {low}")
        return value

    parse.__name__ = what
    return parse


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="iwr-calib", description="Kinematic model and calibration of the IWR hybrid robot",
                epilog="exit status: 0 ok, 2 bad input (one line on stderr), 3 predict with unclosable rows, "
                       "1 internal error")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp, robot=True, units=True, force=True):
        if robot:
            sp.add_argument("--robot", default=None,
                            help="robot config: iwr, thesis_dh or a YAML path (default: the calibration's, else iwr)")
        if units:
            sp.add_argument("--units", choices=("si", "mm-deg"), default="si",
                            help="units of input CSV files: si (m, rad) or mm-deg (mm, deg); outputs are SI")
        if force:
            sp.add_argument("--force", action="store_true", help="overwrite existing outputs (never inputs)")
        sp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)

    s = sub.add_parser("show", help="write an HTML (meshcat) view of the robot")
    common(s, units=False)
    s.add_argument("--out", default="robot.html")
    s.add_argument("--readings", help="q1..q4,l1..l6 comma-separated (m, rad); default home")
    s.set_defaults(func=cmd_show)

    s = sub.add_parser("simulate", help="simulate identification and validation data")
    common(s, units=False)
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--poses", type=_count(1, "pose count"), default=50)
    s.add_argument("--validation-poses", type=_count(1, "pose count"), default=25)
    s.add_argument("--noise", default="laser-tracker", help=NOISE_HELP)
    s.add_argument("--errors", choices=("thesis", "random", "none"), default="random")
    s.add_argument("--model", choices=("full", "dh54", "dh36", "poe60"), help="error model of the true robot")
    s.add_argument("--seed", type=_count(0, "seed"), default=0)
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("calibrate", help="identify the parameters from measurements")
    common(s)
    s.add_argument("data")
    s.add_argument("--out", required=True)
    s.add_argument("--model", choices=("full", "dh54", "dh36", "poe60"), default="full")
    s.add_argument("--method", choices=("lm", "de", "de+lm", "mcmc"), default="lm")
    s.add_argument("--objective", choices=("auto", "inverse", "forward"), default="auto")
    s.add_argument("--noise", default="laser-tracker", help="stated measurement uncertainty: " + NOISE_HELP)
    s.add_argument("--loss", choices=("linear", "soft_l1", "huber", "cauchy"), default="linear")
    s.add_argument("--keep-outliers", action="store_true", help="do not reject outlying poses (only flag them)")
    s.add_argument("--de-preset", choices=("default", "thesis"), default="default")
    s.add_argument("--generations", type=_count(1, "generation count"), help="maximum DE generations")
    s.add_argument("--workers", type=_count(1, "worker count"), default=1,
                   help="processes for DE population evaluation")
    s.add_argument("--samples", type=_count(1, "sample count"), default=200000, help="MCMC samples (all chains)")
    s.add_argument("--chains", type=_count(1, "chain count"), default=4)
    s.add_argument("--seed", type=_count(0, "seed"), default=0)
    s.add_argument("--quiet", action="store_true")
    s.set_defaults(func=cmd_calibrate)

    s = sub.add_parser("predict", help="forward kinematics of readings")
    common(s)
    s.add_argument("input")
    s.add_argument("--out", required=True)
    s.add_argument("--calibration")
    s.set_defaults(func=cmd_predict)

    s = sub.add_parser("validate", help="before/after accuracy on measurements")
    common(s, force=False)
    s.add_argument("data")
    s.add_argument("--calibration")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_validate)

    s = sub.add_parser("identifiability", help="rank, identifiable parameters and lost directions")
    common(s, force=False)
    s.add_argument("data")
    s.add_argument("--model", choices=("full", "dh54", "dh36", "poe60"), default="full")
    s.add_argument("--objective", choices=("auto", "inverse", "forward"), default="auto")
    s.add_argument("--noise", default="laser-tracker")
    s.add_argument("--json", action="store_true")
    s.add_argument("--singular-values", action="store_true", help="include singular values in --json output")
    s.set_defaults(func=cmd_identifiability)

    s = sub.add_parser("export", help="calibrated robot as config YAML and URDF")
    common(s, robot=False, units=False)
    s.add_argument("calibration")
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--name", help="file name stem (default from the calibration)")
    s.set_defaults(func=cmd_export)

    s = sub.add_parser("report", help="HTML report of a calibration")
    common(s, robot=False)
    s.add_argument("calibration")
    s.add_argument("--data", help="validation data CSV")
    s.add_argument("--out", required=True, help="output directory")
    s.set_defaults(func=cmd_report)

    s = sub.add_parser("solidworks", help="reproduce the thesis' Solidworks validation (Ch. 5.3)")
    s.add_argument("--data", default=None, help="Solidworks CSV (default: the embedded data/solidworks_ch5.csv)")
    s.add_argument("--out", default="out/solidworks", help="output directory")
    s.add_argument("--model", choices=("full", "poe60"), default="full")
    s.add_argument("--json", action="store_true")
    s.add_argument("--force", action="store_true")
    s.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    s.set_defaults(func=cmd_solidworks)

    s = sub.add_parser("demo", help="simulate, calibrate and validate the thesis' POE experiment")
    s.add_argument("--out", default="out")
    s.add_argument("--seed", type=_count(0, "seed"), default=0)
    s.add_argument("--force", action="store_true", help="overwrite existing outputs")
    s.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)
    s.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    s.set_defaults(func=cmd_demo)
    return p


@contextlib.contextmanager
def _quiet_numerics(enabled: bool):
    """Silence numpy's floating-point RuntimeWarnings: results are checked for finiteness instead."""
    if not enabled:
        yield
        return
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = argv
    debug = bool(getattr(args, "debug", False)) or "--debug" in argv
    try:
        with _quiet_numerics(not debug):
            return int(args.func(args) or 0)
    except BrokenPipeError:
        with contextlib.suppress(Exception):  # stdout's reader went away: no more output
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return 0
    except UserError as err:
        if debug:
            raise
        print(f"iwr-calib: error: {_first_line(err)}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("iwr-calib: interrupted", file=sys.stderr)
        return 130
    except OSError as err:  # the file system (disk full, permissions) rather than the data
        if debug:
            raise
        where = f"{err.filename}: " if getattr(err, "filename", None) else ""
        print(f"iwr-calib: error: {where}{err.strerror or _first_line(err)}", file=sys.stderr)
        return 2
    except Exception as err:  # a bug: still one line, the traceback with --debug
        if debug:
            raise
        print(f"iwr-calib: internal error: {type(err).__name__}: {_first_line(err)} "
              "(this is a bug; rerun with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
