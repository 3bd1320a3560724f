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
(the noise-free tip poses {xyz, quat} in M, one per data row).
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

    def lines(self) -> list[str]:
        ex = self.experiment
        rob = ex.robot
        n_id, n_va = len(ex.q_id), len(ex.q_va)
        out = [f"simulated {n_id} identification" + (f" + {n_va} validation" if n_va else "")
               + f" poses of serial robot '{rob.name}' (tip {rob.tool_frame}, model {self.model}, errors "
               f"{self.errors}, noise {self.noise_text}, seed {self.seed})"]
        return out + [f"  wrote {f}" for f in self.files]


def _pose_list(T: np.ndarray) -> list[dict]:
    from iwr_calib.model import se3

    return [{"xyz": t[:3, 3].tolist(), "quat": se3.matrix_to_quat(t[:3, :3]).tolist()} for t in T]


def truth_dict(ex, *, model: str, errors: str, seed: int, position_only: bool) -> dict:
    """The ``truth.json`` object of a simulated serial experiment (see the module docstring)."""
    from iwr_calib.calibrate.calfile import _clean, _pose_dict
    from iwr_calib.serial.calibration import param_unit

    rob = ex.robot
    params = [dict(p.to_dict(), unit=param_unit(rob, p), value=float(v)) for p, v in zip(rob.parameters,
                                                                                          ex.theta_true)]
    d = {"format": "iwr-calib/simulation-truth", "version": 1, "robot": "serial", "robot_name": rob.name,
         "urdf": {"source": rob.source}, "tip": rob.tool_frame, "joints": rob.joint_names, "joint_kinds": rob.kinds,
         "model": model, "errors": errors, "seed": seed, "noise": None if ex.noise is None else ex.noise.to_dict(),
         "targets": [{"name": "target1", "kind": "point" if position_only else "frame", "column": 1,
                      "placement": _pose_dict(np.eye(4))}],
         "base": _pose_dict(ex.base_true), "parameters": params,
         "identification_true_poses": _pose_list(ex.truth_id)}
    if len(ex.truth_va):
        d["validation_true_poses"] = _pose_list(ex.truth_va)
    return _clean(d)


def _true_errors(rob, errors: str, model: str, rng_seed: int) -> np.ndarray:
    from iwr_calib.serial.calibration import model_parameters
    from iwr_calib.serial.simulate import random_errors

    if errors not in ERRORS:
        raise ConfigError(f"--errors {errors}: serial robots have the simulated errors {', '.join(ERRORS)} (the "
                          "thesis' preset errors are the IWR's)")
    theta = np.zeros(rob.n_parameters)
    if errors == "random":
        active = model_parameters(rob, model)
        theta[active] = random_errors(rob, np.random.default_rng([rng_seed, 1]))[active]
    return theta


def simulate_serial_files(out, *, robot: str, tip: str | None = None, model: str | None = None,
                          errors: str = "random", n_identification: int = 50, n_validation: int | None = None,
                          noise: Noise | None = LASER_TRACKER, noise_text: str = "laser-tracker",
                          leg_noise: float = 0.0, position_only: bool = False, truth: str | None = None,
                          seed: int = 0, force: bool = False) -> SerialSimulation:
    """Simulate a serial robot and write its CSV file(s) and truth (see the module docstring).

    ``robot``: an example-robot-data name or a URDF path, ``tip`` its tip frame; ``model``
    (``full`` | ``offsets``, default full): which parameters carry true errors; ``noise``: tracker
    noise (position m in M, rotation rad about the tip axes; None: exact).  Every output is checked
    before anything is computed; nothing is overwritten without ``force``.
    """
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.serial.calibration import SERIAL_MODELS
    from iwr_calib.serial.csvdata import write_serial_csv
    from iwr_calib.serial.load import load_serial
    from iwr_calib.serial.simulate import simulate_serial

    model = model or "full"
    if model not in SERIAL_MODELS:
        raise ConfigError(f"--model {model}: serial robots have the error models {', '.join(SERIAL_MODELS)}")
    if leg_noise:
        raise ConfigError("--noise: serial robots have no legs; give SIGMA or SIGMA,SIGMA_ROT (m, rad)")
    rob = load_serial(robot, tip)
    inputs = [] if rob.source.startswith("example-robot-data:") else [rob.source]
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
    theta = _true_errors(rob, errors, model, seed)
    ex = simulate_serial(rob, n_identification=n_identification, n_validation=n_validation, noise=noise,
                         theta_true=theta, seed=seed)
    written = [(files[0], ex.q_id, ex.T_id)] + ([(files[1], ex.q_va, ex.T_va)] if n_validation else [])
    for path, q, T in written:
        write_serial_csv(path, rob, q, T[:, None, :3, 3], None if position_only else T[:, None, :3, :3],
                         force=force, inputs=inputs)
    truth_path = files[-1] if len(files) > 1 else None
    if truth_path is not None:
        d = truth_dict(ex, model=model, errors=errors, seed=seed, position_only=position_only)
        atomic_write_text(truth_path, json.dumps(d, indent=1) + "\n", force=force, inputs=inputs)
    return SerialSimulation(experiment=ex, files=files, errors=errors, model=model, noise_text=noise_text, seed=seed)
