"""``iwr-calib simulate`` for serial robots: simulated measurement CSVs and their truth.

:func:`simulate_serial_files` draws true errors (``random``: uniform within +/-0.5 mm and
+/-0.1 deg for every parameter of the error model, or ``none``), random configurations within the
joint limits and tracker noise (:func:`iwr_calib.serial.simulate.simulate_serial`), and writes
the serial CSV format (:mod:`iwr_calib.serial.csvdata`: one column per moving joint named as in
the URDF, then ``x1,y1,z1`` and, unless ``position_only``, ``qx1,qy1,qz1,qw1`` of the tip frame
in M, SI).  Two layouts of ``out``:

* a file ``*.csv``: the ``n_identification`` poses there, the truth at ``truth`` when given;
* a directory (the IWR's layout): ``identification.csv``, ``validation.csv`` (``n_validation``
  poses, default 25) and ``truth.json``.

``truth.json`` (``format`` "iwr-calib/simulation-truth", ``version`` 1, ``robot`` "serial"):
``robot_name``, ``urdf`` {source}, ``tip``, ``joints``, ``joint_kinds``, ``model``, ``errors``,
``seed``, ``noise``, ``targets``, ``base`` ({xyz, quat}: the pose ``B`` the base parameters
perturb, true ``T_M_W = B exp(base)``), ``parameters`` (the CAL.json parameter identities with
the true ``value``, SI), ``identification_true_poses`` and (directory) ``validation_true_poses``
(the noise-free tip poses {xyz, quat} in M, one per data row).  Each ``targets`` entry: ``name``,
``kind``, ``column``, ``placement`` (nominal, in the tip frame), ``true_placement`` (the truth's,
``placement exp(tau)``), ``known``.

``targets`` (a target YAML, :func:`iwr_calib.measure.targets.load_targets`): the declared
markers are measured instead of the tip frame, columns ``xk,yk,zk`` (``qxk..qwk`` for frames) for
``targetk``, each with the stated noise; ``missing``: a seeded fraction of the readings left
empty (not seen; every row keeps one).  The true placements carry errors like every parameter
(uniform +/-0.5 mm, +/-0.1 deg; none for ``known`` targets, no rotation for points).  The truth
adds ``missing`` and ``identification_true_targets`` / ``validation_true_targets`` (per row, per
target {xyz, quat} in M).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from iwr_calib.calibrate.objectives import LASER_TRACKER, Noise
from iwr_calib.errors import ConfigError, OutputError

if TYPE_CHECKING:
    from iwr_calib.serial.simulate import SerialExperiment

ERRORS = ("random", "none")
MAX_MISSING = 0.9
DEFAULT_VALIDATION_POSES = 25


@dataclass
class SerialSimulation:
    """What :func:`simulate_serial_files` wrote: the experiment and the files."""

    experiment: SerialExperiment
    files: list[Path]
    errors: str
    model: str
    noise_text: str
    seed: int
    targets: tuple = ()
    missing: float = 0.0

    def lines(self) -> list[str]:
        ex = self.experiment
        rob = ex.robot
        n_id, n_va = len(ex.q_id), len(ex.q_va)
        out = [f"simulated {n_id} identification" + (f" + {n_va} validation" if n_va else "")
               + f" poses of serial robot '{rob.name}' (tip {rob.tool_frame}, model {self.model}, errors "
               f"{self.errors}, noise {self.noise_text}, seed {self.seed})"]
        if self.targets:
            out.append(f"  targets {', '.join(f'{t.name} ({t.kind})' for t in self.targets)}, "
                       f"{self.missing:.0%} of the readings left unseen")
        return out + [f"  wrote {f}" for f in self.files]


def _pose_list(T: np.ndarray) -> list[dict]:
    from iwr_calib.model import se3

    return [{"xyz": t[:3, 3].tolist(), "quat": se3.matrix_to_quat(t[:3, :3]).tolist()} for t in T]


def _true_placements(rob, theta: np.ndarray) -> np.ndarray:
    """True target placements in the tip frame ``P_k exp(tau_k) (K, 4, 4)``."""
    from iwr_calib.model import se3

    return np.array([P @ se3.exp6(theta[sl]) for P, sl in zip(rob.target_placements, rob.s_targets)])


def truth_dict(ex, *, model: str, errors: str, seed: int, position_only: bool, targets=(), missing: float = 0.0,
               true_targets: tuple[np.ndarray, ...] = ()) -> dict:
    """The ``truth.json`` object of a simulated serial experiment (see the module docstring)."""
    from iwr_calib.calibrate.calfile import _clean, _pose_dict
    from iwr_calib.serial.calibration import param_unit

    rob = ex.robot
    P_true = _true_placements(rob, ex.theta_true)
    params = [dict(p.to_dict(), unit=param_unit(rob, p), value=float(v)) for p, v in zip(rob.parameters,
                                                                                          ex.theta_true)]
    d = {"format": "iwr-calib/simulation-truth", "version": 1, "robot": "serial", "robot_name": rob.name,
         "urdf": {"source": rob.source}, "tip": rob.tool_frame, "joints": rob.joint_names, "joint_kinds": rob.kinds,
         "model": model, "errors": errors, "seed": seed, "noise": None if ex.noise is None else ex.noise.to_dict(),
         "targets": [{"name": "target1", "kind": "point" if position_only else "frame", "column": 1,
                      "placement": _pose_dict(np.eye(4)), "true_placement": _pose_dict(P_true[0]), "known": False}]
         if not targets else
         [{"name": t.name, "kind": t.kind, "column": t.index, "placement": _pose_dict(t.placement),
           "true_placement": _pose_dict(P), "known": t.known} for t, P in zip(targets, P_true)],
         "base": _pose_dict(ex.base_true), "parameters": params,
         "identification_true_poses": _pose_list(ex.truth_id)}
    if len(ex.truth_va):
        d["validation_true_poses"] = _pose_list(ex.truth_va)
    if targets:
        d["missing"] = missing
        for key, T in zip(("identification_true_targets", "validation_true_targets"), true_targets):
            d[key] = [_pose_list(row) for row in T]
    return _clean(d)


def _true_errors(rob, errors: str, model: str, rng_seed: int, targets=()) -> np.ndarray:
    from iwr_calib.serial.calibration import model_parameters
    from iwr_calib.serial.simulate import random_errors

    if errors not in ERRORS:
        raise ConfigError(f"--errors {errors}: serial robots have the simulated errors {', '.join(ERRORS)} (the "
                          "thesis' preset errors are the IWR's)")
    theta = np.zeros(rob.n_parameters)
    if errors == "random":
        active = model_parameters(rob, model)
        theta[active] = random_errors(rob, np.random.default_rng([rng_seed, 1]))[active]
    for t, sl in zip(targets, rob.s_targets):
        if t.known:
            theta[sl] = 0.0                 # a known placement is exact
        elif t.kind == "point":
            theta[sl.start + 3:sl.stop] = 0.0   # a point has no orientation
    return theta


def simulate_serial_files(out, *, robot: str, tip: str | None = None, model: str | None = None,
                          errors: str = "random", n_identification: int = 50, n_validation: int | None = None,
                          noise: Noise | None = LASER_TRACKER, noise_text: str = "laser-tracker",
                          leg_noise: float = 0.0, position_only: bool = False, truth: str | None = None,
                          seed: int = 0, force: bool = False, targets: str | None = None,
                          missing: float = 0.0) -> SerialSimulation:
    """Simulate a serial robot and write its CSV file(s) and truth (see the module docstring).

    ``robot``: an example-robot-data name or a URDF path, ``tip`` its tip frame; ``model``
    (``full`` | ``offsets``, default full): which parameters carry true errors; ``noise``: tracker
    noise (position m in M, rotation rad about the tip axes; None: exact).  Every output is checked
    before anything is computed; nothing is overwritten without ``force``.  ``targets``: a target
    YAML whose markers are measured (in the tip frame), ``missing``: the fraction of their readings
    left unseen, in [0, 0.9] (module docstring).
    """
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.serial.calibration import SERIAL_MODELS
    from iwr_calib.serial.csvdata import write_serial_csv
    from iwr_calib.serial.load import load_serial
    from iwr_calib.measure.targets import load_targets
    from iwr_calib.serial.simulate import observe_targets, simulate_serial

    model = model or "full"
    if model not in SERIAL_MODELS:
        raise ConfigError(f"--model {model}: serial robots have the error models {', '.join(SERIAL_MODELS)}")
    if leg_noise:
        raise ConfigError("--noise: serial robots have no legs; give SIGMA or SIGMA,SIGMA_ROT (m, rad)")
    if not 0.0 <= missing <= MAX_MISSING:
        raise ConfigError(f"--missing {missing:g}: the fraction of unseen target readings is in [0, {MAX_MISSING:g}]")
    if missing and targets is None:
        raise ConfigError("--missing: only with --targets (the tip frame alone is seen in every row)")
    if targets is not None and position_only:
        raise ConfigError("--position-only: with --targets each target's kind (point or frame) says what is measured")
    specs = load_targets(targets) if targets is not None else ()
    rob = load_serial(robot, tip, n_targets=max(len(specs), 1),
                      target_placements=np.array([t.placement for t in specs]) if specs else None)
    inputs = ([] if rob.source.startswith("example-robot-data:") else [rob.source]) + \
        ([targets] if targets is not None else [])
    out = Path(out)
    if out.suffix.lower() == ".csv":
        if n_validation is not None:
            raise ConfigError("--validation-poses: only with --out DIRECTORY (a .csv file gets the --poses poses)")
        files = [out] + ([Path(truth)] if truth else [])
        n_validation = 0
    else:
        if truth is not None:
            raise ConfigError("--truth: only with --out FILE.csv (a directory gets truth.json)")
        if out.exists() and not out.is_dir():
            raise OutputError(f"{out}: exists and is not a directory (--out names a .csv file or the output "
                              "directory)")
        files = [out / "identification.csv", out / "validation.csv", out / "truth.json"]
        n_validation = DEFAULT_VALIDATION_POSES if n_validation is None else n_validation
    if len(set(map(str, files))) < len(files):
        raise OutputError(f"{files[0]}: --out and --truth name the same file")
    for f in files:
        check_output_path(f, inputs=inputs, force=force)
    theta = _true_errors(rob, errors, model, seed, specs)
    ex = simulate_serial(rob, n_identification=n_identification, n_validation=n_validation, noise=noise,
                         theta_true=theta, seed=seed)
    sets = [(files[0], ex.q_id)] + ([(files[1], ex.q_va)] if n_validation else [])
    true_targets: list[np.ndarray] = []
    for i, (path, q) in enumerate(sets):
        if specs:      # the markers of the targets file; the tip frame (last) is the truth's pose
            T_all = rob.target_poses(q, model=ex.model_true, tip=True)
            true_targets.append(T_all[:, :-1])
            if i == 0:
                ex.truth_id = T_all[:, -1]
            else:
                ex.truth_va = T_all[:, -1]
            p, R = observe_targets(T_all[:, :-1], [t.kind for t in specs], noise, missing,
                                   np.random.default_rng([seed, 2 + i]))
            write_serial_csv(path, rob, q, p, R, numbers=[t.index for t in specs], kinds=[t.kind for t in specs],
                             force=force, inputs=inputs)
        else:
            T = ex.T_id if i == 0 else ex.T_va
            write_serial_csv(path, rob, q, T[:, None, :3, 3], None if position_only else T[:, None, :3, :3],
                             force=force, inputs=inputs)
    truth_path = files[-1] if len(files) > 1 else None
    if truth_path is not None:
        d = truth_dict(ex, model=model, errors=errors, seed=seed, position_only=position_only, targets=specs,
                       missing=missing, true_targets=tuple(true_targets))
        atomic_write_text(truth_path, json.dumps(d, indent=1) + "\n", force=force, inputs=inputs)
    return SerialSimulation(experiment=ex, files=files, errors=errors, model=model, noise_text=noise_text, seed=seed,
                            targets=specs, missing=missing)
