"""Benchmark: an 80-pose calibration under load against the unloaded calibration of the same poses.

    python benchmarks/bench_loads.py [--poses 80] [--repeat 5] [--json benchmarks/bench_loads.json]

Two measurement files of the same configurations of a perturbed IWR with secret stiffnesses are
written: the unloaded poses (no wrench columns) and the poses under random loads (3 kN, 300 N m,
columns fx..mz).  Each is calibrated by the command line (``iwr-calib calibrate``, a new process
per run, the whole command timed); the figure is the ratio of the median wall times.  Issue
"stiffness" asks for at most 3x.  The machine's load average is recorded with the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def write_files(directory: Path, n: int, seed: int = 0) -> tuple[Path, Path]:
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.measure.csvio import Measurements, write_measurements
    from iwr_calib.model import elastostatics as E
    from iwr_calib.model import se3
    from iwr_calib.model.robot import load_robot
    from iwr_calib.model.workspace import sample_configurations

    rob = load_robot("iwr")
    rng = np.random.default_rng(seed)
    em = EM.make_error_model("full", rob.geometry, rob.config)
    theta = rng.normal(0, 1, em.n) * np.where([p.unit == "rad" for p in em.parameters], 1e-3, 0.5e-3)
    truth = em.geometry(theta)
    s = rng.uniform(-0.4, 0.6, 10)
    cfg = sample_configurations(rob.geometry, rob.ranges, n, seed + 1)
    W = np.zeros((n, 6))
    W[:, :3] = rng.uniform(-3000, 3000, (n, 3))
    W[:, 3:] = rng.uniform(-300, 300, (n, 3))
    noise = se3.exp6(rng.normal(0, 3e-6, (n, 6)))
    paths = []
    for name, w in (("unloaded.csv", np.zeros_like(W)), ("loaded.csv", W)):
        T = E.loaded_tool_poses(truth, cfg.q, cfg.legs, w, s, rob.stiffness).T_M_T @ noise
        meas = Measurements(q=cfg.q, legs=cfg.legs, position=T[:, :3, 3], quat=se3.matrix_to_quat(T[:, :3, :3]),
                            wrench=w if name == "loaded.csv" else None)
        write_measurements(directory / name, meas)
        paths.append(directory / name)
    return paths[0], paths[1]


def run(data: Path, out: Path, extra: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "iwr_calib", "-q", "calibrate", str(data), "--out", str(out), "--force",
                    "--noise", "3e-6", *extra], check=True, env=env, capture_output=True)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=80)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default=str(Path(__file__).with_name("bench_loads.json")))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        unloaded, loaded = write_files(d, args.poses)
        rows = {"unloaded (inverse objective, the default)": (unloaded, []),
                "unloaded (forward objective)": (unloaded, ["--objective", "forward"]),
                "loaded (geometry + 10 stiffnesses)": (loaded, [])}
        times: dict[str, list[float]] = {k: [] for k in rows}
        for _ in range(args.repeat):               # interleaved: the machine's load hits every row alike
            for k, (path, extra) in rows.items():
                times[k].append(run(path, d / "cal.json", extra))
        cal = json.loads((d / "cal.json").read_text())
    med = {k: float(np.median(v)) for k, v in times.items()}
    base = med["unloaded (inverse objective, the default)"]
    result = {"poses": args.poses, "repeat": args.repeat, "load_average": os.getloadavg(),
              "median_wall_s": med, "min_wall_s": {k: float(np.min(v)) for k, v in times.items()},
              "ratio_loaded_to_unloaded_default": med["loaded (geometry + 10 stiffnesses)"] / base,
              "ratio_loaded_to_unloaded_forward": med["loaded (geometry + 10 stiffnesses)"] /
              med["unloaded (forward objective)"],
              "stiffness_words": cal.get("stiffness", {}).get("words")}
    Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    for k, v in med.items():
        print(f"{k:45s} median {v:.2f} s (min {min(times[k]):.2f} s)")
    print(f"loaded / unloaded (default): {result['ratio_loaded_to_unloaded_default']:.2f}x; "
          f"loaded / unloaded (forward): {result['ratio_loaded_to_unloaded_forward']:.2f}x; "
          f"load average {result['load_average'][0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
