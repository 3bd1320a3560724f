"""The serial family's steps of the shared jobs: options, reading a file, calibrating, summaries.

Calibration (:func:`calibrate_robot`): the robot gets the file's targets (a ``--targets`` YAML
gives their nominal placements in the tip frame, ``known`` and ``std``); ``--prior`` chooses the
Gaussian prior on the joint parameters (default ``cv``: per-group scales by cross-validation,
:mod:`iwr_calib.serial.priors`); :func:`iwr_calib.serial.calibration.calibrate_serial` fits through
the shared engine.
"""

from __future__ import annotations

import numpy as np

from iwr_calib.errors import ConfigError, DataError, UserError

#: ``--model`` values of serial robots (``full`` first: the default).
MODELS = ("full", "offsets")
#: A fitted joint error beyond these (m, rad) is a diverged fit, not a manufacturing error.
MAX_ERROR = {"m": 0.1, "rad": 0.5}


def check_options(opts, tip: str | None = None) -> None:
    """Refuse ``calibrate`` options serial robots do not have (one line)."""
    if opts.model is not None and opts.model not in MODELS:
        raise ConfigError(f"--model {opts.model}: serial robots have the error models {', '.join(MODELS)}")
    if opts.method != "lm":
        raise ConfigError(f"--method {opts.method}: serial robots are calibrated with lm (least squares / MAP)")
    if opts.loss != "linear":
        raise ConfigError(f"--loss {opts.loss}: serial robots use the linear loss (outliers are rejected explicitly)")
    if opts.objective not in ("auto", "forward"):
        raise ConfigError(f"--objective {opts.objective}: serial robots have the forward objective only")
    parse_prior(opts.prior)


def parse_prior(text: str | None):
    """``--prior``: ``cv`` (the default: per-group scales by cross-validation), ``none`` or a scale (> 0)."""
    if text == "none":
        return None
    if text is None or text == "cv":
        return "cv"
    try:
        s = float(text)
    except ValueError:
        s = float("nan")
    if not (np.isfinite(s) and s > 0):
        raise UserError(f"--prior {text!r}: give none, cv or a positive scale of the default prior std")
    return s


def read_data(rob, path: str, *, units: str = "si", targets=None, need_measurements: bool = True):
    """A serial measurement CSV as a :class:`~iwr_calib.measure.dataset.Dataset`: ``q`` the joint
    readings, no legs, ``targets`` the measured targets (declared by ``targets``, a YAML path or
    Target tuple, else unknown targets at the tip frame), the loads ``wrench`` (``fx..mz``) and the
    tracker ``station`` of each row when the file has them."""
    from iwr_calib.files import file_sha256
    from iwr_calib.measure.dataset import Dataset
    from iwr_calib.measure.targets import Target, TargetData, default_target, load_targets
    from iwr_calib.serial.csvdata import read_serial_csv

    sd = read_serial_csv(path, rob, units, need_targets=need_measurements)
    spec = {}
    if targets is not None:
        declared = load_targets(targets) if not isinstance(targets, tuple) else targets
        for t in declared:
            if t.index not in sd.target_numbers:
                raise ConfigError(f"{targets}: target {t.name} has no columns x{t.index},y{t.index},z{t.index} in "
                                  f"{path}")
            k = sd.target_numbers.index(t.index)
            if t.kind != sd.kinds[k]:
                raise ConfigError(f"{targets}: target {t.name} is a {t.kind}, but {path} measures it as a "
                                  f"{sd.kinds[k]}")
            spec[t.index] = t
    tg: tuple[Target, ...] = tuple(spec.get(num, default_target(num, kind))
                                   for num, kind in zip(sd.target_numbers, sd.kinds))
    R = np.full(sd.p.shape[:2] + (3, 3), np.nan) if sd.R is None else sd.R
    td = TargetData(tg, sd.p, R) if tg else None
    return Dataset(q=sd.q, legs=np.zeros((sd.n, 0)), rows=sd.rows, source=str(path), sha256=file_sha256(path),
                   extra=sd.extra, targets=td, wrench=sd.wrench, station=sd.station)


def robot_with_targets(robot_arg, tip, data):
    """The serial robot carrying the data's targets (placements of their declaration, else T's origin)."""
    from iwr_calib.serial.load import load_serial

    P = np.array([t.placement for t in data.targets.targets])
    return load_serial(robot_arg, tip, n_targets=len(P), target_placements=P)


def calibrate_robot(rob, data, opts, *, robot_arg=None, tip=None):
    """Calibrate a serial robot on ``data`` (module docstring); the result carries what CAL.json needs."""
    from iwr_calib.serial.calibration import calibrate_serial
    from iwr_calib.serial.priors import choose_prior

    td = data.targets
    assert td is not None   # read_data always gives the targets
    if rob.n_targets != len(td.targets) or any(not np.array_equal(t.placement, P)
                                               for t, P in zip(td.targets, rob.target_placements)):
        rob = robot_with_targets(robot_arg if robot_arg is not None else rob.source or rob.name, tip or rob.tool_frame,
                                 data)
    fixed, std = [], np.full(rob.n_parameters, np.inf)
    for k, t in enumerate(td.targets):
        sl = np.arange(rob.n_parameters)[rob.s_targets[k]]
        if t.known:
            fixed += list(sl)
        elif t.std is not None:
            std[sl[:3]], std[sl[3:]] = t.std
    known = {t.index: (t.known, None if t.std is None else list(t.std)) for t in td.targets
             if t.known or t.std is not None}
    kw = dict(noise=opts.noise, model=opts.model or "full", reject_outliers=opts.reject_outliers,
              fixed=np.array(fixed, dtype=int))
    R = None if not np.isfinite(td.rotation).any() else td.rotation
    from iwr_calib.calibrate.loads import has_loads

    from iwr_calib.calibrate.stations import several_stations

    prior = parse_prior(opts.prior)
    loaded = has_loads(data.wrench)
    stations = several_stations(data.station)
    if (loaded or stations) and prior == "cv":  # the cross-validated prior is a single-frame, unloaded fit
        prior = None if opts.prior is None else "cv"
        if prior == "cv":
            raise ConfigError("--prior cv: not available for data under load (fx..mz) or from several stations; give "
                              "none or a scale")
    if not isinstance(prior, float):       # no explicit prior scale: the data alone must determine the fit
        check_enough_data(rob, data.q, td.position, R, opts.noise, kw["model"], kw["fixed"])
    prior_std, prior_info = choose_prior(rob, data.q, td.position, R, prior=prior, extra_std=std, seed=opts.seed,
                                         **kw)
    if (loaded or stations) and prior_info is None:
        prior_info = {"selected_by": "default under load or with several stations: no prior (cross-validation needs "
                                     "unloaded single-station data)",
                      "scale": None, "scales": {}, "cv_rms_m": None, "cross_validation": None, "std": {}}
    cal = calibrate_serial(rob, data.q, p_targets=td.position, R_targets=R, prior_std=prior_std,
                           wrench=data.wrench if loaded else None, stiffness=opts.stiffness,
                           station=data.station if stations else None, reference_station=opts.reference_station, **kw)
    cal.record = {"kinds": [t.kind for t in td.targets], "numbers": [t.index for t in td.targets],
                  "rows": data.rows, "prior": prior_info, "known": known, "source": data.source,
                  "sha256": data.sha256}
    return cal


def check_enough_data(rob, q, p, R, noise, model: str, fixed) -> None:
    """Refuse data whose residuals cannot determine the parameters they move (a prior chosen by
    cross-validation cannot make up for them): more measured residuals than the rank of the data's
    own Jacobian at the registered nominal robot are needed."""
    from iwr_calib.serial.calibration import model_parameters, register_serial_base
    from iwr_calib.serial.objective import SerialObjective, analyse_serial

    B = register_serial_base(rob, q, p)
    obj = SerialObjective(rob, q, noise=noise, base=B, p_targets=p, R_targets=R)
    active = np.setdiff1d(model_parameters(rob, model), np.asarray(fixed, dtype=int))
    rank = analyse_serial(obj.jacobian(rob.zero())[:, active], tuple(rob.parameters[i] for i in active)).rank
    n_obs = int(obj.observed.sum())
    if n_obs <= rank:
        per = max(int(round(n_obs / max(obj.n, 1))), 1)
        need = rank // per + 1
        raise DataError(f"{obj.n} poses give {n_obs} residuals for the {rank} parameters they determine of "
                        f"{rob.name!r} ({per} per pose): need at least {need} poses, preferably {3 * need} spread over "
                        "the joint ranges (or give --prior SCALE for a MAP fit of fewer poses)")


def divergence(cal) -> str | None:
    """Why a serial calibration ran away (a joint parameter beyond :data:`MAX_ERROR`), or None."""
    rob = cal.robot
    roots = {nm for nm, j in zip(rob.joint_names, rob.joint_ids) if rob.model.parents[j] == 0}
    for i in cal.identified:
        p = cal.parameters[i]
        lim = MAX_ERROR.get(p.unit)
        if p.kind == "placement" and p.element in roots:
            continue                  # a root joint's placement carries the base (where the tracker stood)
        if p.element in rob.joint_names and lim is not None and not abs(cal.theta[i]) <= lim:
            return (f"the fit diverged: {p.name} moved {cal.theta[i]:.4g} {p.unit} from nominal; check the data for "
                    "gross errors, the units (--units), the joint columns and the robot (--robot/--tip)")
    return None


def summary_lines(cal) -> list[str]:
    """The console summary of a fresh serial calibration (mm for lengths)."""
    rob, fit, ident = cal.robot, cal.fit, cal.identifiability
    prior = cal.record.get("prior")
    out = [f"calibrated serial robot '{rob.name}' (tip {rob.tool_frame}) with model "
           f"{cal.model_name} ({'MAP' if cal.prior_std is not None else 'lm'}): {len(cal.identified)} of "
           f"{ident.n_parameters} parameters identifiable, {fit['n_used']}/{fit['n_poses']} poses used"]
    out.append(f"  position residuals: rms {fit['pos_rms_m'] * 1e3:.4f} mm, max {fit['pos_max_m'] * 1e3:.4f} mm")
    if "rot_rms_rad" in fit:
        out.append(f"  rotation residuals: rms {np.rad2deg(fit['rot_rms_rad']):.5f} deg")
    if prior is not None:
        cv = prior.get("cross_validation")
        sc = prior["scales"]
        txt = "  prior: none" if all(v is None for v in sc.values()) else \
            "  prior: " + ", ".join(f"{g} {'none' if v is None else f'{v:g}'}" for g, v in sc.items()) + \
            " x default std"
        if cv:
            txt += f" (chosen by {cv['folds']}-fold cross-validation, held-out rms {cv['rms_m_chosen'] * 1e3:.4f} mm)"
        out.append(txt)
    if cal.stiffness is not None:
        from iwr_calib.serial.calfile import serial_stiffness_block

        block = serial_stiffness_block(cal)
        assert block is not None
        for j in block["joints"]:
            if j["identified"] and j["value"] is not None:
                std = f" +/- {j['std']:.3g}" if j["std"] is not None else ""
                out.append(f"  stiffness {j['joint']}: {j['value']:.4g}{std} {j['unit']} (nominal {j['nominal']:.4g})")
    rows = cal.record.get("rows")
    for o in cal.outliers:
        row = int(rows[o["index"]]) if rows is not None else o["index"] + 1
        out.append(f"  outlier: data row {row} (score {o['score']:.1f} robust sigmas) excluded")
    return out


def save_calibration(cal, path, *, force: bool, inputs, provenance: dict):
    """Write a fresh serial calibration's CAL.json (:mod:`iwr_calib.serial.calfile`)."""
    from iwr_calib.serial.calfile import save_serial_calibration, serial_calibration_dict

    rec = cal.record
    prov = dict(provenance, source=rec["source"], sha256=rec["sha256"])
    d = serial_calibration_dict(cal, kinds=rec["kinds"], numbers=rec["numbers"], data_rows=rec["rows"],
                                prior=rec["prior"], known=rec["known"], extra_provenance=prov)
    return save_serial_calibration(d, path, force=force, inputs=inputs)
