"""The ``iwr-calib simulate`` job, for every robot family: simulated measurement files and their truth.

Steps, the same for every family:

1. options: the family refuses what it has not (:meth:`~iwr_calib.family.protocol.RobotFamily.simulation_model`:
   ``--errors``, ``--model``, a leg sigma in ``--noise``); shared rules for ``--missing`` (in [0, 0.9],
   only with ``--targets``), ``--position-only`` (not with ``--targets``) and the layout of ``--out``;
2. every output is checked before anything is computed (never over an input, nor an existing file
   without ``force``);
3. one generator seeded by ``seed`` draws, in this order, the true robot (the family's
   :meth:`true_robot`: errors on the nominal robot carrying the targets), the readings of all poses
   (:meth:`sample_readings`: in the true robot's workspace / limits), the measurement noise and the
   unseen readings (:func:`iwr_calib.measure.observation.observe_targets`), the noise of the sensor
   readings (:meth:`add_reading_noise`: the IWR's legs, the third number of ``--noise``); between
   them the family gives the true tool and target poses (:meth:`true_poses`);
4. the files are written atomically.  Same seed, same options: the same files, byte for byte.

Layouts of ``out``: a directory gets ``identification.csv`` (``n_identification`` poses),
``validation.csv`` (``n_validation``, default 25) and ``truth.json``; a file ``*.csv`` gets the
``n_identification`` poses, and the truth goes to ``truth`` when given.

Columns (SI, quaternions xyzw): the family's readings (the IWR: ``q1..q4,l1..l6``; serial robots:
their moving joints, named as in the URDF), then what the instrument measured: without targets
the tool frame (the IWR: plain ``x,y,z,qx,qy,qz,qw``; serial robots: the tip frame as target 1,
``x1..qw1``; ``position_only``: the positions only); with ``targets`` (a target YAML) each
declared target ``k`` in ``xk,yk,zk`` and, for frames, ``qxk..qwk``, empty cells where unseen.
Both families read these files back (``calibrate --targets T.yaml`` for targets).

``truth.json`` (``format`` "iwr-calib/simulation-truth", ``version`` 1): ``family``, the family's
keys (:meth:`truth_block`; the IWR: ``robot`` = the config's name, ``true_geometry``; serial:
``robot`` "serial", ``urdf``, ``tip``, ``joints``, ``joint_kinds``, ``base``; both ``robot_name`` and
``parameters`` with the true ``value``), ``model``, ``errors``, ``seed``, ``noise``,
``reading_noise_m``, ``position_only``, ``targets`` (when targets are measured: ``name``, ``kind``,
``column``, ``placement`` and ``true_placement`` in the tool frame, ``known``),
``identification_true_poses`` and ``validation_true_poses`` (the noise-free tool/tip poses in M,
one per data row, {xyz, quat}); with ``targets`` also ``missing`` and
``identification_true_targets`` / ``validation_true_targets`` (per row, per target, in M).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from iwr_calib.errors import ConfigError, OutputError, UserError
from iwr_calib.family.protocol import SimulateOptions, TrueRobot, supports
from iwr_calib.jobs.common import family_of, input_files

#: Validation poses of ``--out DIRECTORY`` when not given.
DEFAULT_VALIDATION_POSES = 25
#: The simulate methods a family must have.
CAPABILITIES = ("simulation_model", "true_robot", "sample_readings", "true_poses", "add_reading_noise", "truth_block")
FORMAT = "iwr-calib/simulation-truth"


@dataclass(eq=False)
class Simulation:
    """What :func:`simulate_files` made: the truth, every row's exact and measured values, the files.

    Rows ``0..n_identification-1`` are the identification poses, the others the validation poses.
    ``readings (N, R)`` exact, ``measured_readings`` as written (with reading noise); ``tool (N, 4, 4)``
    and ``targets (N, K, 4, 4)`` the true poses in M; ``position (N, K, 3)`` / ``rotation (N, K, 3, 3)``
    what was written for the measured frames (NaN: unseen, or no rotation)."""

    family: Any
    robot: Any
    truth: TrueRobot
    files: list[Path]
    n_identification: int
    n_validation: int
    readings: np.ndarray
    measured_readings: np.ndarray
    tool: np.ndarray
    targets: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    labels: list[str]
    kinds: list[str]
    errors: str
    noise_text: str
    seed: int
    missing: float = 0.0
    declared: tuple = field(default_factory=tuple)

    def lines(self) -> list[str]:
        """The console summary."""
        rob = self.robot
        desc = "".join(f"{k} {v}, " for k, v in self.family.describe(rob).items())
        out = [f"simulated {self.n_identification} identification"
               + (f" + {self.n_validation} validation" if self.n_validation else "")
               + f" poses of {self.family.name} robot '{rob.name}' ({desc}model {self.truth.model}, errors "
               f"{self.errors}, noise {self.noise_text}, seed {self.seed})"]
        if self.declared:
            out.append(f"  targets {', '.join(f'{t.name} ({t.kind})' for t in self.declared)}, "
                       f"{self.missing:.0%} of the readings left unseen")
        return out + [f"  wrote {f}" for f in self.files]


def output_files(out: str | Path, truth: str | None, n_validation: int | None) -> tuple[list[Path], int]:
    """The files of ``--out`` (and ``--truth``) and the validation pose count (module docstring)."""
    out = Path(out)
    if out.suffix.lower() == ".csv":
        if n_validation is not None:
            raise ConfigError("--validation-poses: only with --out DIRECTORY (a .csv file gets the --poses poses)")
        files = [out] + ([Path(truth)] if truth else [])
        if len(set(map(str, files))) < len(files):
            raise OutputError(f"{out}: --out and --truth name the same file")
        return files, 0
    if truth is not None:
        raise ConfigError("--truth: only with --out FILE.csv (a directory gets truth.json)")
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a directory (--out names a .csv file or the output directory)")
    return ([out / "identification.csv", out / "validation.csv", out / "truth.json"],
            DEFAULT_VALIDATION_POSES if n_validation is None else n_validation)


def check_missing(missing: float | None, targets: str | None, position_only: bool) -> float:
    """The unseen fraction of ``--missing`` (0 when not given), checked against ``--targets``."""
    from iwr_calib.measure.observation import MAX_MISSING

    value = 0.0 if missing is None else float(missing)
    if not 0.0 <= value <= MAX_MISSING:
        raise ConfigError(f"--missing {value:g}: the fraction of unseen target readings is in [0, {MAX_MISSING:g}]")
    if value and targets is None:
        raise ConfigError("--missing: only with --targets (the tool frame alone is seen in every row)")
    if targets is not None and position_only:
        raise ConfigError("--position-only: with --targets each target's kind (point or frame) says what is measured")
    return value


def simulate_files(out: str | Path, *, robot: str | None = None, tip: str | None = None, model: str | None = None,
                   errors: str = "random", n_identification: int = 50, n_validation: int | None = None,
                   noise: str | None = "laser-tracker", truth: str | None = None, targets: str | None = None,
                   missing: float | None = None, position_only: bool = False, seed: int = 0, force: bool = False,
                   family=None, loads: str | None = None) -> Simulation:
    """Simulate a robot of any family and write its measurement CSV file(s) and truth (module docstring).

    ``noise``: the text of ``--noise`` (:func:`iwr_calib.measure.dataset.parse_noise`: ``laser-tracker``,
    ``none``, ``SIGMA[,SIGMA_ROT[,SIGMA_LEG]]`` in m, rad, m; an explicit SIGMA_LEG also perturbs
    the leg readings); ``targets``: a target YAML whose markers are measured; ``missing``: the
    fraction of their readings left unseen; ``position_only``: the tool frame's position only;
    ``loads``: ``F_MAX,M_MAX`` (N, N m): a wrench per row on the tool (tip) frame, force and moment
    each in a uniformly random direction with a magnitude uniform in [0, max], and secret joint
    stiffnesses (:func:`parse_loads`; written as ``fx..mz``, the truth in ``truth.json``'s ``stiffness``).
    Raises :class:`~iwr_calib.errors.UserError` subclasses (one line) before writing anything.
    """
    from iwr_calib.files import check_output_path, write_json
    from iwr_calib.measure.csv_write import measurement_columns, write_measurement_csv
    from iwr_calib.measure.dataset import parse_noise
    from iwr_calib.measure.observation import observe_targets, pose_dict, pose_list

    fam = family_of(family, robot)
    if not all(supports(fam, m) for m in CAPABILITIES):
        raise UserError(f"simulate: the {fam.name} family cannot simulate robots")
    sigma = parse_noise(noise)
    # SIGMA,SIGMA_ROT,SIGMA_LEG: the third number also perturbs the simulated sensor readings
    reading_noise = sigma.leg if (sigma is not None and noise and noise.count(",") == 2) else 0.0
    fam.check_model(model)
    load_max = parse_loads(loads)
    missing_fraction = check_missing(missing, targets, position_only)
    declared: tuple = ()
    if targets is not None:
        from iwr_calib.measure.targets import load_targets

        declared = load_targets(targets)
    rob = fam.load_robot(robot, tip=tip)
    opts = SimulateOptions(model=model, errors=errors, reading_noise=reading_noise, targets=declared,
                           position_only=position_only)
    opts.model = fam.simulation_model(rob, opts)
    inputs = input_files(fam, rob, targets)
    files, n_va = output_files(out, truth, n_validation)
    for f in files:
        check_output_path(f, inputs=inputs, force=force)

    rng = np.random.default_rng(seed)
    true = fam.true_robot(rob, opts, rng)
    labels = [str(t.index) for t in true.targets] or [""]          # no targets: the tool frame's plain x,y,z
    kinds = [t.kind for t in true.targets] or ["point" if position_only else "frame"]
    columns = list(fam.reading_names(true.robot)) + measurement_columns(labels, kinds)
    clash = sorted({c for c in columns if columns.count(c) > 1})
    if clash:
        raise ConfigError(f"{robot}: reading column(s) {', '.join(clash)} clash with the measurement columns; "
                          "rename the joint(s)")
    n = n_identification + n_va
    readings, tool = fam.sample_readings(rob, true, n, rng)
    wrench = s_true = None
    if load_max is not None:             # drawn after the readings: unloaded runs keep their draws
        s_true = fam.true_stiffness(true.robot, rng)
        wrench = random_wrenches(n, *load_max, rng)
    pose = fam.true_poses(rob, true, readings, tool=tool, wrench=wrench, stiffness=s_true)
    frames = pose.targets if true.targets else pose.tool[:, None]
    position, rotation = observe_targets(frames, kinds, sigma, missing_fraction, rng)
    measured = fam.add_reading_noise(rob, readings, reading_noise, rng) if reading_noise else readings

    sets = [slice(0, n_identification)] + ([slice(n_identification, n)] if n_va else [])
    for path, rows in zip(files, sets):
        from iwr_calib.measure.csv_columns import WRENCH

        extra = None if wrench is None else {c: wrench[rows, j] for j, c in enumerate(WRENCH)}
        write_measurement_csv(path, fam.reading_names(true.robot), measured[rows], position[rows],
                              None if "frame" not in kinds else rotation[rows], labels, kinds, force=force,
                              inputs=inputs, extra=extra)
    if len(files) > len(sets):
        d: dict = {"format": FORMAT, "version": 1, "family": fam.name}
        d.update(fam.truth_block(rob, true))
        d.update({"model": true.model, "errors": errors, "seed": seed,
                  "noise": None if sigma is None else sigma.to_dict(), "reading_noise_m": reading_noise,
                  "position_only": bool(position_only)})
        if s_true is not None:
            assert load_max is not None
            d["loads"] = {"force_max_N": load_max[0], "moment_max_Nm": load_max[1]}
            d["stiffness"] = fam.stiffness_truth(true.robot, s_true)
        if true.targets:
            d["targets"] = [{"name": t.name, "kind": t.kind, "column": t.index, "placement": pose_dict(t.placement),
                             "true_placement": pose_dict(P), "known": t.known}
                            for t, P in zip(true.targets, true.true_placements)]
        for key, rows in zip(("identification_true_poses", "validation_true_poses"), sets):
            d[key] = pose_list(pose.tool[rows])
        if declared:
            d["missing"] = missing_fraction
            for key, rows in zip(("identification_true_targets", "validation_true_targets"), sets):
                d[key] = pose_list(pose.targets[rows])
        write_json(files[-1], d, force=force, inputs=inputs)
    return Simulation(family=fam, robot=rob, truth=true, files=files, n_identification=n_identification,
                      n_validation=n_va, readings=readings, measured_readings=measured, tool=pose.tool,
                      targets=pose.targets, position=position, rotation=rotation, labels=labels, kinds=kinds,
                      errors=errors, noise_text=noise or "laser-tracker", seed=seed, missing=missing_fraction,
                      declared=declared)


def parse_loads(text: str | None) -> tuple[float, float] | None:
    """``--loads F_MAX,M_MAX`` (N, N m): two non-negative numbers, not both zero; None without the option."""
    if text is None:
        return None
    try:
        f, m = (float(x) for x in str(text).split(","))
    except ValueError:
        raise UserError(f"--loads {text!r}: give F_MAX,M_MAX (the largest force in N and moment in N m on the tool "
                        "frame, e.g. 3000,300)") from None
    if not (np.isfinite(f) and np.isfinite(m) and f >= 0 and m >= 0 and f + m > 0):
        raise UserError(f"--loads {text!r}: F_MAX and M_MAX are non-negative (N, N m) and not both zero")
    return f, m


def random_wrenches(n: int, force_max: float, moment_max: float, rng: np.random.Generator) -> np.ndarray:
    """``(n, 6)`` wrenches ``[f, m]``: each a uniformly random direction times a magnitude uniform in [0, max]."""
    def part(vmax):
        d = rng.standard_normal((n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return d * rng.uniform(0.0, vmax, (n, 1))
    f = part(force_max)
    return np.hstack([f, part(moment_max)])
