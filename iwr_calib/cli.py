"""The ``iwr-calib`` command line.

Commands (names and options are a contract): ``show``, ``simulate``, ``calibrate``,
``predict``, ``validate``, ``identifiability``, ``export``, ``report``, ``demo``.  A user
mistake prints one line ``iwr-calib: error: ...`` on stderr and exits with status 2
(``--debug`` shows the traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from .errors import UserError

NOISE_HELP = ("measurement noise: 'laser-tracker' (0.003 mm, 3e-6 rad), 'none', or SIGMA[,SIGMA_ROT[,SIGMA_LEG]] "
              "(position in m, rotation in rad, leg in m; SIGMA alone sets all three)")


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


def parse_noise(text: str | None, allow_none: bool = True):
    from .objectives import LASER_TRACKER, Noise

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
    if not 1 <= len(parts) <= 3 or any(not np.isfinite(p) or p < 0 for p in parts) or (not allow_none and parts[0] == 0):
        raise UserError(f"--noise {text!r}: {NOISE_HELP}")
    pos = parts[0]
    rot = parts[1] if len(parts) > 1 else pos
    leg = parts[2] if len(parts) > 2 else pos
    if pos == 0 and rot == 0 and leg == 0:
        return None
    return Noise(leg=leg or 1e-12, position=pos or 1e-12, rotation=rot or 1e-12)


def load_dataset(path: str, robot, units: str = "si", need_pose: bool = False):
    """Read a measurement CSV into a :class:`~iwr_calib.objectives.Dataset`."""
    from .io import read_measurements
    from .objectives import Dataset

    meas = read_measurements(path, units=units, ranges=robot.ranges)
    data = Dataset.from_measurements(meas)
    if need_pose and not (data.has_pose or data.has_position):
        raise UserError(f"{path}: no measured tool pose (x,y,z[,qx,qy,qz,qw]) or wire lengths (r1..r6)")
    return data


def _robot(args):
    from .robot import load_robot

    return load_robot(args.robot)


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


# ----------------------------------------------------------------------------- commands
def cmd_show(args) -> int:
    from .robot import load_robot

    robot = load_robot(args.robot)
    readings = None
    if args.readings:
        try:
            readings = [float(x) for x in args.readings.split(",")]
        except ValueError:
            raise UserError("--readings takes 10 comma-separated numbers q1..q4,l1..l6 (m, rad)") from None
        if len(readings) != 10:
            raise UserError(f"--readings takes 10 numbers q1..q4,l1..l6, got {len(readings)}")
    from .io import check_output_path
    from .view import write_robot_html

    check_output_path(args.out, force=args.force)
    path = write_robot_html(robot, [np.array(readings) if readings else robot.home_readings()], args.out)
    print(f"wrote {path}")
    return 0


def cmd_simulate(args) -> int:
    from . import simulate as S
    from .io import check_output_path
    from .calfile import _clean
    from .export import geometry_to_config
    from .io import atomic_write_text
    from .objectives import Dataset

    robot = _robot(args)
    noise = parse_noise(args.noise)
    model = args.model or (("dh54" if "dh" in robot.config["carriage"] else "poe60") if args.errors == "thesis" else "full")
    if args.poses < 1 or args.validation_poses < 1:
        raise UserError("--poses and --validation-poses must be at least 1")
    out = Path(args.out)
    files = [out / "identification.csv", out / "validation.csv", out / "truth.json"]
    for f in files:
        check_output_path(f, force=args.force)
    ex = S.simulate(robot, model=model, errors=args.errors, n_identification=args.poses,
                    n_validation=args.validation_poses, noise=noise, seed=args.seed)
    from .io import Measurements, write_measurements
    from . import se3

    def write(path, d: Dataset):
        meas = Measurements(q=d.q, legs=d.legs, position=d.T_M_T[:, :3, 3], quat=se3.matrix_to_quat(d.T_M_T[:, :3, :3]))
        write_measurements(path, meas, force=args.force)

    write(files[0], ex.identification)
    write(files[1], ex.validation)
    truth = {"format": "iwr-calib/simulation-truth", "version": 1, "robot": robot.name, "model": model,
             "errors": args.errors, "seed": args.seed, "noise": None if noise is None else noise.to_dict(),
             "parameters": [dict(p.to_dict(), value=float(v)) for p, v in zip(ex.model.parameters, ex.theta_true)],
             "true_geometry": geometry_to_config(ex.true_geometry, robot.config, f"{robot.name}_true"),
             "validation_true_poses": [{"xyz": T[:3, 3].tolist(), "quat": se3.matrix_to_quat(T[:3, :3]).tolist()}
                                       for T in ex.validation_truth]}
    atomic_write_text(files[2], json.dumps(_clean(truth), indent=1) + "\n", force=args.force)
    print(f"simulated {args.poses} identification + {args.validation_poses} validation poses of '{robot.name}' "
          f"(model {model}, errors {args.errors}, noise {args.noise or 'laser-tracker'}, seed {args.seed})")
    for f in files:
        print(f"  wrote {f}")
    return 0


def cmd_calibrate(args) -> int:
    from .calfile import save_calibration
    from .identify import DEOptions, calibrate
    from .io import check_output_path

    robot = _robot(args)
    check_output_path(args.out, inputs=[args.data], force=args.force)
    data = load_dataset(args.data, robot, args.units, need_pose=True)
    noise = parse_noise(args.noise, allow_none=False)
    method = args.method
    de = DEOptions.thesis() if args.de_preset == "thesis" else DEOptions()
    de.seed = args.seed
    if args.generations:
        de.maxiter = args.generations
    de.workers = args.workers
    progress = Progress("differential evolution", enabled=not args.quiet)
    base_method = "lm" if method == "mcmc" else method
    cal = calibrate(robot, data, model=args.model, objective=args.objective, method=base_method, noise=noise,
                    loss=args.loss, reject_outliers=not args.keep_outliers, de=de, progress=progress)
    progress.close()
    extra = {"seed": args.seed, "command": " ".join(sys.argv)}
    if method == "mcmc":
        from .bayes import run_mcmc

        out_chain = Path(args.out).with_suffix(".chain.npz")
        check_output_path(out_chain, inputs=[args.data], force=args.force)
        prog = Progress("mcmc", enabled=not args.quiet)
        cal = run_mcmc(robot, data, cal, n_samples=args.samples, n_chains=args.chains, seed=args.seed,
                       progress=prog, chain_path=out_chain, force=args.force)
        prog.close()
        cal.method = "mcmc"
    path = save_calibration(cal, args.out, force=args.force, inputs=[args.data], extra_provenance=extra)
    fit = cal.fit
    ident = cal.identifiability
    print(f"calibrated '{robot.name}' with model {cal.model} ({cal.objective} objective, {cal.method}): "
          f"{ident.rank} of {ident.n_parameters} parameters identifiable, {fit['n_used']}/{fit['n_poses']} poses used")
    if "legs_rms_m" in fit:
        print(f"  leg residuals: rms {fit['legs_rms_m'] * 1e3:.4f} mm, max {fit['legs_max_m'] * 1e3:.4f} mm")
    if "pos_rms_m" in fit:
        print(f"  position residuals: rms {fit['pos_rms_m'] * 1e3:.4f} mm")
    b = cal.geometry.base
    print(f"  base (S in M): xyz {np.round(b[:3, 3] * 1e3, 4).tolist()} mm")
    for o in cal.outliers:
        print(f"  outlier: data row {o['row']} (score {o['score']:.1f} robust sigmas) excluded")
    if ident.dropped:
        print(f"  {len(ident.dropped)} unidentifiable direction(s) held at nominal (see 'unidentifiable' in {path.name})")
    print(f"wrote {path}")
    return 0


def _geometry_for(args, robot):
    """Calibrated geometry (from --calibration) or the nominal one (base = measurement frame)."""
    if getattr(args, "calibration", None):
        from .calfile import load_calibration

        return load_calibration(args.calibration).geometry
    return robot.geometry


def cmd_predict(args) -> int:
    from . import kinematics as K
    from . import se3
    from .io import Measurements, check_output_path, read_measurements, write_measurements

    robot = _robot(args)
    check_output_path(args.out, inputs=[args.input] + ([args.calibration] if args.calibration else []),
                      force=args.force)
    meas = read_measurements(args.input, units=args.units, ranges=robot.ranges)
    geom = _geometry_for(args, robot)
    fk = K.tool_poses(geom, meas.q, meas.legs, raise_on_failure=False)
    bad = np.nonzero(~fk.converged)[0]
    for j in bad:
        print(f"iwr-calib: warning: {args.input}: row {int(meas.rows[j])}: loops could not be closed "
              "(outside the workspace?); pose written as empty", file=sys.stderr)
    pos = fk.T_M_T[:, :3, 3].copy()
    quat = se3.matrix_to_quat(fk.T_M_T[:, :3, :3])
    pos[bad] = np.nan
    quat[bad] = np.nan
    extra = {k: v for k, v in (meas.extra or {}).items()}
    out = Measurements(q=meas.q, legs=meas.legs, position=pos, quat=quat, extra=extra, rows=meas.rows) \
        if not len(bad) else None
    if out is None:
        _write_predict_with_gaps(args.out, meas, pos, quat, args.force, args.input)
    else:
        write_measurements(args.out, out, force=args.force, inputs=[args.input])
    print(f"predicted {meas.n - len(bad)} of {meas.n} tool poses -> {args.out}")
    return 0 if not len(bad) else 3


def _write_predict_with_gaps(path, meas, pos, quat, force, input_path):
    from .io import atomic_write_text

    cols = ["q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6", "x", "y", "z", "qx", "qy", "qz", "qw"]
    lines = [",".join(cols)]
    for j in range(meas.n):
        vals = list(meas.q[j]) + list(meas.legs[j]) + list(pos[j]) + list(quat[j])
        lines.append(",".join("" if not np.isfinite(v) else repr(float(v)) for v in vals))
    atomic_write_text(path, "\n".join(lines) + "\n", force=force, inputs=[input_path])


def cmd_validate(args) -> int:
    from .validate import before_after

    robot = _robot(args)
    data = load_dataset(args.data, robot, args.units, need_pose=True)
    calibrated = None
    if args.calibration:
        from .calfile import load_calibration

        calibrated = load_calibration(args.calibration).geometry
    ba = before_after(robot.geometry, calibrated, data)
    if args.json:
        print(json.dumps(ba, indent=1))
    else:
        print(f"validation on {data.n} poses of {args.data} (before: nominal '{robot.name}' with the base registered)")
        print(format_before_after(ba))
    return 0


def cmd_identifiability(args) -> int:
    from . import errormodels as EM
    from .identifiability import analyse
    from .objectives import Objective
    from .registration import register_base

    robot = _robot(args)
    data = load_dataset(args.data, robot, args.units, need_pose=True)
    kind = args.objective if args.objective != "auto" else ("inverse" if data.has_pose else "forward")
    nominal = robot.geometry.copy(base=register_base(robot.geometry, data.q, data.legs, data.position)) \
        if args.model in ("full", "poe60") else robot.geometry
    em = EM.make_error_model(args.model, nominal, robot.config)
    obj = Objective(data, kind, parse_noise(args.noise, allow_none=False))
    ident = analyse(obj.jacobian(em, em.zero()), em.parameters)
    idle = [f"q{k + 1}" for k in range(4) if np.ptp(data.q[:, k]) == 0]
    d = ident.to_dict()
    d["model"] = args.model
    d["objective"] = kind
    d["n_poses"] = data.n
    d["joints_never_moved"] = idle
    if args.json:
        d.pop("singular_values", None) if not args.singular_values else None
        print(json.dumps(d, indent=1))
        return 0
    print(f"model {args.model}, {kind} objective, {data.n} poses: rank {ident.rank} of {ident.n_parameters} "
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
    from .calfile import load_calibration
    from .export import export_robot

    cal = load_calibration(args.calibration)
    name = args.name or cal.data.get("geometry", {}).get("name", "iwr_calibrated")
    header = (f"Calibrated IWR geometry exported by iwr-calib from {cal.path.name}\n"
              f"model {cal.data.get('model')}, method {cal.data.get('method')}; SI units; load with "
              f"iwr_calib.load_robot(path)")
    y, u = export_robot(cal.geometry, cal.robot_config, args.out, name, header=header, force=args.force,
                        inputs=[args.calibration])
    print(f"wrote {y}\nwrote {u}")
    return 0


def cmd_report(args) -> int:
    from .report import write_report

    out = write_report(args.calibration, data=args.data, out_dir=args.out, force=args.force, units=args.units)
    print(f"wrote {out}")
    return 0


def cmd_solidworks(args) -> int:
    from .solidworks import run_solidworks

    return run_solidworks(data=args.data, out_dir=args.out, model=args.model, force=args.force, as_json=args.json)


def cmd_demo(args) -> int:
    from .demo import run_demo

    return run_demo(out_dir=args.out, seed=args.seed, force=True, quick=args.quick)


# ----------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="iwr-calib", description="Kinematic model and calibration of the IWR hybrid robot")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp, robot=True, units=True, force=True):
        if robot:
            sp.add_argument("--robot", default="iwr", help="robot config: iwr, thesis_dh or a YAML path (default iwr)")
        if units:
            sp.add_argument("--units", choices=("si", "mm-deg"), default="si", help="units of input CSV files")
        if force:
            sp.add_argument("--force", action="store_true", help="overwrite existing outputs")
        sp.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)

    s = sub.add_parser("show", help="write an HTML (meshcat) view of the robot")
    common(s, units=False)
    s.add_argument("--out", default="robot.html")
    s.add_argument("--readings", help="q1..q4,l1..l6 comma-separated (m, rad); default home")
    s.set_defaults(func=cmd_show)

    s = sub.add_parser("simulate", help="simulate identification and validation data")
    common(s, units=False)
    s.add_argument("--out", required=True, help="output directory")
    s.add_argument("--poses", type=int, default=50)
    s.add_argument("--validation-poses", type=int, default=25)
    s.add_argument("--noise", default="laser-tracker", help=NOISE_HELP)
    s.add_argument("--errors", choices=("thesis", "random", "none"), default="random")
    s.add_argument("--model", choices=("full", "dh54", "dh36", "poe60"), help="error model of the true robot")
    s.add_argument("--seed", type=int, default=0)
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
    s.add_argument("--keep-outliers", action="store_true", help="do not reject outlying poses")
    s.add_argument("--de-preset", choices=("default", "thesis"), default="default")
    s.add_argument("--generations", type=int, help="maximum DE generations")
    s.add_argument("--workers", type=int, default=1, help="processes for DE population evaluation")
    s.add_argument("--samples", type=int, default=200000, help="MCMC samples (all chains)")
    s.add_argument("--chains", type=int, default=4)
    s.add_argument("--seed", type=int, default=0)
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
    s.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
    s.set_defaults(func=cmd_solidworks)

    s = sub.add_parser("demo", help="simulate, calibrate and validate the thesis' POE experiment")
    s.add_argument("--out", default="out")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)
    s.add_argument("--debug", action="store_true", help=argparse.SUPPRESS)
    s.set_defaults(func=cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = args.debug or "--debug" in argv
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:
        return 0
    except UserError as err:
        if debug:
            raise
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        print(f"iwr-calib: error: {msg}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("iwr-calib: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
