"""Calibrating the IWR for the shared ``calibrate`` job: its methods (LM, DE, DE+LM, MCMC), its
checks and its console summary.

The fit itself is :func:`iwr_calib.calibrate.identify.calibrate` (registration, identifiability,
the shared engine); MCMC samples the posterior around the least-squares fit
(:func:`iwr_calib.bayes.pipeline.run_mcmc`, the chain saved next to CAL.json).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from iwr_calib.errors import ConfigError

#: ``--method`` values of the IWR.
METHODS = ("lm", "de", "de+lm", "mcmc")
#: ``--model`` values of the IWR (``full`` first: the default).
MODELS = ("full", "dh54", "dh36", "poe60", "dh54-linear")
#: A fitted error beyond these (m, rad) is a diverged fit, not a robot's manufacturing error.
MAX_ERROR = {"m": 0.1, "rad": 0.5}


def check_options(opts, tip: str | None = None) -> None:
    """Refuse options the IWR does not have (one line naming them)."""
    given = [f"--{k}" for k, v in (("tip", tip), ("prior", opts.prior)) if v is not None]
    if opts.model == "offsets":
        given.append("--model offsets")
    if given:
        raise ConfigError(f"{', '.join(given)}: only for serial robots (--robot <example-robot-data name> or "
                          "<file.urdf>)")
    if opts.model is not None and opts.model not in MODELS:
        raise ConfigError(f"--model {opts.model}: the IWR has the error models {', '.join(MODELS)}")
    if opts.method not in METHODS:
        raise ConfigError(f"--method {opts.method}: the IWR is calibrated with {', '.join(METHODS)}")
    if opts.method == "mcmc":
        from iwr_calib.bayes.options import check_chains_and_samples

        check_chains_and_samples(opts.samples, opts.chains)


def chain_path(path: Path) -> Path:
    """Where MCMC's chain goes: next to CAL.json."""
    return Path(path).with_suffix(".chain.npz")


def calibrate_robot(rob, data, opts):
    """Calibrate ``rob`` on ``data`` with the options of the ``calibrate`` job (a Calibration)."""
    from iwr_calib.calibrate.identify import DE_LM_GENERATIONS, DEOptions, calibrate

    de = DEOptions.thesis() if opts.de_preset == "thesis" else DEOptions()
    de.seed = opts.seed
    if opts.generations:
        de.maxiter = opts.generations
    elif opts.method == "de+lm":
        de.maxiter = DE_LM_GENERATIONS
    de.workers = opts.workers
    cal = calibrate(rob, data, model=opts.model or "full", objective=opts.objective,
                    method="lm" if opts.method == "mcmc" else opts.method, noise=opts.noise, loss=opts.loss,
                    reject_outliers=opts.reject_outliers, de=de, progress=opts.progress, stiffness=opts.stiffness,
                    reference_station=opts.reference_station)
    if opts.method == "mcmc":
        if cal.stiffness is not None or cal.stations is not None:
            raise ConfigError("--method mcmc: not available for data under load (fx..mz) or from several stations; "
                              "use lm")
        from iwr_calib.bayes.pipeline import run_mcmc

        assert opts.chain_path is not None   # set by the job (calibration_outputs)
        cal = run_mcmc(rob, data, cal, n_samples=opts.samples, n_chains=opts.chains, seed=opts.seed,
                       progress=opts.mcmc_progress, chain_path=opts.chain_path, force=opts.force)
        cal.method = "mcmc"
    return cal


def divergence(cal) -> str | None:
    """Why a calibration's parameters ran away (a gross error in the data), or None."""
    kept = [o["row"] for o in cal.outliers if not o.get("rejected", True)]
    hint = (f"; rows {', '.join(map(str, kept[:10]))}{' ...' if len(kept) > 10 else ''} look like outliers and "
            "were kept (--keep-outliers)") if kept else ""
    for p, v in zip(cal.parameters, cal.theta):
        limit = MAX_ERROR.get(p.unit)
        if limit is not None and not abs(v) <= limit:
            return (f"the fit diverged: {p.name} ({p.describe()}) moved {v:.4g} {p.unit} from nominal; "
                    f"check the data for gross errors, the units (--units) and the robot (--robot){hint}")
    return None


def summary_lines(rob, cal) -> list[str]:
    """The console summary of a fresh calibration (mm for lengths)."""
    ident, fit = cal.identifiability, cal.fit
    out = [f"calibrated '{rob.name}' with model {cal.model} ({cal.objective} objective, {cal.method}): "
           f"{len(ident.identifiable)} of {ident.n_parameters} parameters identifiable, "
           f"{fit['n_used']}/{fit['n_poses']} poses used"]
    if "legs_rms_m" in fit:
        out.append(f"  leg residuals: rms {fit['legs_rms_m'] * 1e3:.4f} mm, max {fit['legs_max_m'] * 1e3:.4f} mm")
    if "pos_rms_m" in fit:
        out.append(f"  position residuals: rms {fit['pos_rms_m'] * 1e3:.4f} mm")
    b = cal.geometry.base
    out.append(f"  base (S in M): xyz {np.round(b[:3, 3] * 1e3, 4).tolist()} mm")
    if cal.stiffness is not None:
        out += stiffness_lines(cal)
    for o in cal.outliers:
        worst = max(abs(x) for x in o["residuals"][:3]) if cal.objective == "forward" else \
            max(abs(x) for x in o["residuals"])
        state = "excluded" if o.get("rejected", True) else "flagged, kept (--keep-outliers)"
        out.append(f"  outlier: data row {o['row']} (score {o['score']:.1f} robust sigmas, largest residual "
                   f"{worst * 1e3:.4f} mm) {state}")
    return out


def stiffness_lines(cal) -> list[str]:
    """Console lines of the identified stiffnesses next to nominal (calibration under load)."""
    from iwr_calib.calibrate.calfile import stiffness_block

    block = stiffness_block(cal)
    assert block is not None
    out = [f"  stiffness: {block['words']}"]
    for j in block["joints"]:
        if j["identified"]:
            std = f" +/- {j['std']:.3g}" if j["std"] is not None else ""
            out.append(f"    {j['joint']}: {j['value']:.4g}{std} {j['unit']} (nominal {j['nominal']:.4g})")
    return out
