"""Held-out accuracy on FIGAROH's real example data: iwr-calib vs FIGAROH 1.0.2 (issue 13).

Data (committed, see data/figaroh/README.md): the UR10 poses (``ur10_pose.csv``, full pose of
``wrist_3_link``, 23 rows) and the TIAGo motion-capture marker 1 (``tiago_marker1.csv``, 34 rows).
Protocol: ``--splits`` repeated random 70/30 splits (seeded); each method is fitted on the 70 %
and predicts the 30 %; the number is the *pooled* held-out position error, rms over every
held-out pose of every split (mm).  Ours:

* ``default``: what ``iwr-calib calibrate`` does without options (``--model full --prior cv``):
  per-group prior scales (translations, rotations, offsets) by linearised 5-fold
  cross-validation on the training part only, no prior unless it helps by 1 %;
* ``lm``: complete placement model (``--model full``), least squares, outlier rejection, no prior
  (``--prior none``);
* ``map-cv``: the same with Gaussian priors (1 mm / 1 mrad per joint parameter x one scale), the
  scale chosen by 5-fold nonlinear cross-validation on the training part only
  (:func:`~iwr_calib.serial.priors.cross_validate_prior`, the ``--prior cv`` of release 0.2);
* ``offsets``: base, joint offsets and the target (``--model offsets``).

FIGAROH 1.0.2 with its example settings (``full_params``, base ``universe``, tool frames
``wrist_3_link`` / ``wrist_ft_tool_link``, ``outlier_threshold`` 0.02 / 0.05 m, TIAGo ``tool_pose``;
``regularization_coefficient`` must be 0 in 1.0 (removed), so its default ``structural``
estimation) and, second, its ``map_cv`` estimation, run through its ``BaseCalibration`` (train
CSV as ``source_file``, test CSV as ``validation_data_file``) when ``import figaroh`` works;
otherwise the numbers measured with FIGAROH 1.0.2 on the same 20 splits (seed 0) are printed,
marked as not run now (:data:`MEASURED_FIGAROH_MM`).  FIGAROH in its own venv, beside ours::

    python -m venv /tmp/figvenv
    echo "import site; site.addsitedir('$PWD/.venv/lib/python3.11/site-packages')" \
        > /tmp/figvenv/lib/python3.11/site-packages/zz_iwr.pth
    /tmp/figvenv/bin/pip install figaroh==1.0.2
    /tmp/figvenv/bin/python benchmarks/serial_figaroh.py --figaroh-methods structural,map_cv

Run:  ``.venv/bin/python benchmarks/serial_figaroh.py [--splits 20] [--only ur10|tiago] [--json out.json]
[--md out.md]``
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DATA = ROOT / "data" / "figaroh"

from iwr_calib.calibrate.objectives import Noise  # noqa: E402
from iwr_calib.measure.targets import load_targets  # noqa: E402
from iwr_calib.serial.calibration import calibrate_serial  # noqa: E402
from iwr_calib.serial.csvdata import read_serial_csv  # noqa: E402
from iwr_calib.serial.load import load_serial  # noqa: E402
from iwr_calib.serial.priors import (  # noqa: E402
    choose_prior,
    cross_validate_prior,
    default_prior_std,
    heldout_position_errors,
)

#: FIGAROH 1.0.2 measured here (20 splits, seed 0; pooled held-out position rms, mm; benchmarks/serial_figaroh.md),
#: printed when it cannot run.  Its example settings use the ``structural`` estimation.
MEASURED_FIGAROH_MM = {"ur10": {"structural": 4.515, "map_cv": 4.318}, "tiago": {"structural": 4.870, "map_cv": 4.200}}

DATASETS = {
    "ur10": {"csv": "ur10_pose.csv", "robot": str(DATA / "ur10_robot.urdf"), "tip": "wrist_3_link", "targets": None,
             "noise": Noise(position=1e-3, rotation=2e-3)},     # FIGAROH: orientation weight 0.5 (m vs rad)
    "tiago": {"csv": "tiago_marker1.csv", "robot": "tiago", "tip": "wrist_ft_tool_link",
              "targets": "tiago_marker1_targets.yaml", "noise": Noise(position=1e-3, rotation=1e-3)},
}


def _require_data() -> None:
    missing = [DATA / d["csv"] for d in DATASETS.values() if not (DATA / d["csv"]).is_file()]
    if missing:
        sys.exit(f"serial_figaroh: missing data {', '.join(map(str, missing))} (see data/figaroh/README.md; "
                 "python data/figaroh/convert.py makes the converted CSVs from the FIGAROH originals)")


def load(name: str):
    spec = DATASETS[name]
    probe = load_serial(spec["robot"], spec["tip"])
    data = read_serial_csv(DATA / spec["csv"], probe)
    P = None
    if spec["targets"]:
        P = np.stack([t.placement for t in load_targets(DATA / spec["targets"])])
    robot = load_serial(spec["robot"], spec["tip"], n_targets=data.n_targets, target_placements=P)
    return robot, data, spec


def splits(n: int, k: int, seed: int):
    rng = np.random.default_rng(seed)
    n_train = int(round(0.7 * n))
    for _ in range(k):
        perm = rng.permutation(n)
        yield np.sort(perm[:n_train]), np.sort(perm[n_train:])


def ours(robot, data, spec, train, test, variant: str) -> tuple[np.ndarray, dict]:
    kw = dict(noise=spec["noise"], model="offsets" if variant == "offsets" else "full")
    R = None if data.R is None else data.R[train]
    info = {}
    prior = None
    if variant == "default":
        prior, rec = choose_prior(robot, data.q[train], data.p[train], R, prior="cv", **kw)
        assert rec is not None     # "cv" always records its choice
        info["scales"] = rec["scales"]
    elif variant == "map-cv":
        cv = cross_validate_prior(robot, data.q[train], data.p[train], R, **kw)
        info["scale"] = cv["scale"]
        prior = default_prior_std(robot, cv["scale"]) if np.isfinite(cv["scale"]) else None
    cal = calibrate_serial(robot, data.q[train], p_targets=data.p[train], R_targets=R, prior_std=prior, **kw)
    return heldout_position_errors(robot, cal, data.q[test], data.p[test]), info


# ----------------------------------------------------------------------------- FIGAROH (optional)
FIGAROH_SETTINGS = {
    "ur10": {"tool_frame": "wrist_3_link", "measure": [True] * 6, "outlier_eps": 0.02, "tip_pose": [0.0] * 6,
             "raw": "ur10_calibration.csv", "joints": ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                                       "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]},
    "tiago": {"tool_frame": "wrist_ft_tool_link", "measure": [True, True, True, False, False, False],
              "outlier_eps": 0.05, "tip_pose": [0.2163, 0.03484, 0.004, 0.0, -1.57, -1.57],
              "raw": "tiago_qualysis_base_hand_calibration.csv",
              "joints": ["torso_lift_joint"] + [f"arm_{i}_joint" for i in range(1, 8)]},
}


#: FIGAROH estimation methods: the example settings (structural); ``map_cv`` (its cross-validated
#: priors) is available with ``--figaroh-methods structural,map_cv`` (about 20x slower).
FIGAROH_METHODS = ("structural",)


def figaroh_available() -> bool:
    try:
        import figaroh.calibration.base_calibration  # noqa: F401
    except Exception:  # noqa: BLE001 - any import problem means "not available here"
        return False
    return True


def _write_rows(path: Path, header: list[str], rows: list[list[str]]) -> None:
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)


def figaroh_split(name: str, train, test, workdir: Path, estimation: str = "structural") -> np.ndarray:
    """FIGAROH fitted on ``train`` rows of its raw CSV; position errors (m) of the ``test`` rows."""
    import csv

    import yaml

    s = FIGAROH_SETTINGS[name]
    with open(DATA / s["raw"], newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    _write_rows(workdir / "train.csv", header, [body[i] for i in train])
    _write_rows(workdir / "test.csv", header, [body[i] for i in test])
    marker = {"name": "marker1", "reference_joint": "wrist_3_joint" if name == "ur10" else "arm_7_joint",
              "measurable_dof": s["measure"], "sensor_type": "mocap"}
    calib = {"enabled": True, "type": "kinematic_calibration",
             "parameters": {"calibration_level": "full_params", "include_non_geometric": False,
                            "regularization_coefficient": 0.0, "outlier_threshold": s["outlier_eps"]},
             "kinematics": {"base_frame": "universe", "tool_frame": s["tool_frame"]},
             "measurements": {"markers": [marker], "poses": {"base_pose": [0.0] * 6, "tool_pose": s["tip_pose"]}},
             "data": {"source_file": str(workdir / "train.csv"), "validation_data_file": str(workdir / "test.csv"),
                      "number_of_samples": len(train)}}
    if estimation != "structural":
        calib["parameters"]["estimation"] = {"method": estimation}
    cfg = {"robot": {"name": name, "properties": {"joints": {"active_joints": s["joints"]}}},
           "tasks": {"calibration": calib}}
    (workdir / "config.yaml").write_text(yaml.safe_dump(cfg))
    import types

    import pinocchio as pin

    from iwr_calib.serial.load import example_robot_urdf

    urdf = DATA / "ur10_robot.urdf" if name == "ur10" else example_robot_urdf("tiago")
    model = pin.buildModelFromUrdf(str(urdf))              # kinematics only (FIGAROH's loader wants meshes)
    robot = types.SimpleNamespace(model=model, data=model.createData(), q0=pin.neutral(model))
    from figaroh.calibration.base_calibration import BaseCalibration

    cal = BaseCalibration(robot, str(workdir / "config.yaml"))
    cal.calib_config["known_baseframe"] = False
    cal.calib_config["known_tipframe"] = False
    import contextlib
    import io
    import logging

    import warnings

    logging.getLogger("figaroh").setLevel(logging.ERROR)
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cal.initialize()
        cal.solve(enable_logging=False)
        m = cal._compute_validation_metrics()
    # pooled: every held-out pose (rmse * sqrt(n) squared = sum of squares)
    return np.full(m["n_val_samples"], m["pos_rmse_calibrated_mm"] * 1e-3)


def _rows(d: dict, variants: list[str]) -> list[str]:
    out = [f"ours {v:8s} {d[v]['pooled_rms_mm']:7.3f} mm   ({d[v]['seconds_per_split']:.2f} s/split)" for v in variants]
    for key in [k for k in d if k.startswith("figaroh-")]:
        f = d[key]
        extra = f"   ({f['seconds_per_split']:.2f} s/split)" if "seconds_per_split" in f else ""
        out.append(f"{key:13s} {f['pooled_rms_mm']:7.3f} mm   [{f['source']}]{extra}")
    return out


def _markdown(out: dict, variants: list[str], argv) -> str:
    lines = ["# Serial robots on FIGAROH's real data: iwr-calib vs FIGAROH 1.0.2", "",
             f"`benchmarks/serial_figaroh.py {' '.join(argv)}`: {out['splits']} random 70/30 splits (seed "
             f"{out['seed']}); pooled held-out position rms over every held-out pose of every split; time per split "
             "(fit and, where used, its cross-validation) on a shared 2-core machine.", ""]
    names = list(out["datasets"])
    keys = [k for k in variants] + sorted({k for d in out["datasets"].values() for k in d if k.startswith("figaroh-")})
    lines += ["| method | " + " | ".join(f"{n} ({out['datasets'][n]['n_poses']} poses) mm | s/split" for n in names)
              + " |", "|---|" + "---:|---:|" * len(names)]
    for k in keys:
        cells = []
        for n in names:
            f = out["datasets"][n].get(k)
            cells += ["" if f is None else f"{f['pooled_rms_mm']:.3f}",
                      "" if f is None or "seconds_per_split" not in f else f"{f['seconds_per_split']:.2f}"]
        label = f"ours {k}" if k in variants else k
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += ["", f"FIGAROH run here: {out['figaroh_ran']}.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--splits", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", choices=sorted(DATASETS))
    ap.add_argument("--variants", default="default,lm,map-cv,offsets")
    ap.add_argument("--no-figaroh", action="store_true", help="do not run FIGAROH even if importable")
    ap.add_argument("--figaroh-methods", default=",".join(FIGAROH_METHODS),
                    help="FIGAROH estimation methods (structural, map_cv, ...)")
    ap.add_argument("--json", help="write every number to this file")
    ap.add_argument("--md", help="write the table (markdown) to this file")
    args = ap.parse_args(argv)
    _require_data()
    run_fig = not args.no_figaroh and figaroh_available()
    variants = [v for v in args.variants.split(",") if v]
    fig_methods = [m for m in args.figaroh_methods.split(",") if m]
    out = {"splits": args.splits, "seed": args.seed, "figaroh_ran": run_fig, "figaroh_methods": fig_methods,
           "datasets": {}}
    for name in ([args.only] if args.only else list(DATASETS)):
        robot, data, spec = load(name)
        res = {v: [] for v in variants}
        chosen: dict = {v: [] for v in variants}
        times = {v: 0.0 for v in variants}
        fig = {e: [] for e in fig_methods}
        fig_time = {e: 0.0 for e in fig_methods}
        for train, test in splits(data.n, args.splits, args.seed):
            for v in variants:
                t0 = time.perf_counter()
                e, info = ours(robot, data, spec, train, test, v)
                times[v] += time.perf_counter() - t0
                res[v].append(e)
                if "scale" in info:
                    chosen[v].append(None if not np.isfinite(info["scale"]) else info["scale"])
                if "scales" in info:
                    chosen[v].append(info["scales"])
            for est in fig_methods if run_fig else ():
                t0 = time.perf_counter()
                with tempfile.TemporaryDirectory() as tmp:
                    fig[est].append(figaroh_split(name, train, test, Path(tmp), est))
                fig_time[est] += time.perf_counter() - t0
        d = {"n_poses": data.n, "robot": robot.name, "tip": robot.tool_frame}
        for v in variants:
            e = np.concatenate(res[v])
            d[v] = {"pooled_rms_mm": float(np.sqrt(np.mean(e**2)) * 1e3), "median_mm": float(np.median(e) * 1e3),
                    "seconds_per_split": times[v] / args.splits}
            if chosen[v]:
                d[v]["scales"] = chosen[v]
        for est in fig_methods:
            if run_fig:
                e = np.concatenate(fig[est])
                d[f"figaroh-{est}"] = {"pooled_rms_mm": float(np.sqrt(np.mean(e**2)) * 1e3),
                                       "seconds_per_split": fig_time[est] / args.splits,
                                       "source": "run here (figaroh 1.0.2)"}
            elif MEASURED_FIGAROH_MM[name].get(est) is not None and args.splits == 20 and args.seed == 0:
                d[f"figaroh-{est}"] = {"pooled_rms_mm": MEASURED_FIGAROH_MM[name][est],
                                       "source": "measured with figaroh 1.0.2 on these splits, not run now"}
        out["datasets"][name] = d
        print(f"{name} ({data.n} poses, {args.splits} random 70/30 splits): pooled held-out position rms")
        for line in _rows(d, variants):
            print("  " + line)
    if args.md:
        Path(args.md).write_text(_markdown(out, variants, argv if argv is not None else sys.argv[1:]))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
