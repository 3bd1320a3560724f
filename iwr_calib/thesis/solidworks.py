"""The thesis' Solidworks validation (Ch. 5.3), reproduced and compared with its Tables 13-15.

Data: ``data/solidworks_ch5.csv`` (45 poses; readings of Table 11, wire lengths of Table 12,
converted to SI).  Tool poses come from the 3-2-1 wires (:mod:`iwr_calib.measure.wires`), in the wire
frame {w} = the measurement frame M.  Poses 1-25 identify, 26-45 verify, as in the thesis.

What :func:`reproduce` does:

* estimates the **noise floor** of the data: the wire lengths are rounded to 0.01 mm, so a
  Monte Carlo over uniform +/-0.005 mm wire errors gives the leg and pose errors that no model
  can remove;
* reports the **identifiability** of the ``full`` model on these data (q1 and q3 never move);
* calibrates on poses 1-25 (inverse objective, outlier rejection, the manufacturing-tolerance
  prior of :func:`iwr_calib.calibrate.presets.tolerances` so the 25 poses do not chase rounding noise
  along weakly observed directions) and **explains** every rejected pose by the single
  reading whose correction makes it fit;
* validates on poses 26-45 before (nominal geometry, base registered on the identification
  poses) and after calibration, and puts the thesis' own errors next to ours (Table 14 leg
  lengths and Table 15 poses against Tables 11-12).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.config import DATA_DIR
from iwr_calib.calibrate.identify import Calibration, calibrate
from iwr_calib.calibrate.objectives import Dataset, Noise
from iwr_calib.calibrate.registration import register_base
from iwr_calib.calibrate.validate import pose_errors, summarize

DATA_PATH = DATA_DIR / "solidworks_ch5.csv"
THESIS_TABLES_PATH = DATA_DIR / "thesis_tables_14_15.csv"
WIRE_ROUNDING = 5e-6  # half of the 0.01 mm print resolution (m)
READINGS = ("q1", "q2", "q3", "q4", "l1", "l2", "l3", "l4", "l5", "l6")


def load_solidworks(path: str | Path | None = None, robot=None) -> Dataset:
    """The Solidworks dataset with tool poses computed from the wires (poses in {w})."""
    from iwr_calib.measure.csvio import read_measurements

    meas = read_measurements(path or DATA_PATH, ranges=None if robot is None else robot.ranges)
    _check_columns(meas)
    return Dataset.from_measurements(meas)


#: Columns beyond q1..q4, l1..l6 that the Solidworks reproduction needs.
EXTRA_COLUMNS = ("pose", "set", "thesis_phi", "thesis_theta", "thesis_psi", "thesis_x", "thesis_y", "thesis_z")
SETS = ("identification", "verification")


def _check_columns(meas) -> None:
    """The Solidworks data need the pose number, the set of each pose and the printed poses: else exit 2."""
    from iwr_calib.errors import InputError

    src = meas.source
    missing = [c for c in EXTRA_COLUMNS if c not in meas.extra]
    if missing:
        raise InputError(f"{src}: header: column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                         f"{'are' if len(missing) > 1 else 'is'} missing (the Solidworks data need "
                         f"{','.join(EXTRA_COLUMNS)})")
    if meas.position is None and meas.wires is None:
        raise InputError(f"{src}: header: the Solidworks data need wire lengths r1..r6 or positions x,y,z")
    if meas.extra["pose"].dtype.kind != "i":
        raise InputError(f"{src}: column pose: pose numbers must be integers")
    for k, value in enumerate(meas.extra["set"]):
        if value not in SETS:
            raise InputError(f"{src}: row {meas.rows[k]}, column set: {str(value)[:40]!r} is not one of "
                             f"{', '.join(SETS)}")
    for name in SETS:
        if not np.any(meas.extra["set"] == name):
            raise InputError(f"{src}: column set: no row is in the set {name!r}")
    for c in EXTRA_COLUMNS[2:]:
        if meas.extra[c].dtype.kind not in "if":
            raise InputError(f"{src}: column {c}: expected numbers")


def noise_floor(geom, data: Dataset, wires: np.ndarray, n: int = 200, seed: int = 0) -> dict:
    """Leg and pose errors caused by the wire rounding alone (Monte Carlo, uniform +/-0.005 mm)."""
    from iwr_calib.measure.wires import load_wire_system, pose_from_wires

    ws = load_wire_system()
    rng = np.random.default_rng(seed)
    T0 = pose_from_wires(ws, wires)
    l0 = K.leg_lengths(geom, data.q, T0)
    N = len(wires)
    noisy = wires[None] + rng.uniform(-WIRE_ROUNDING, WIRE_ROUNDING, (n,) + wires.shape)
    T1 = pose_from_wires(ws, noisy.reshape(n * N, 6)).reshape(n, N, 4, 4)   # all samples in one call
    dl = K.leg_lengths(geom, data.q, T1) - l0
    dp = np.linalg.norm(T1[..., :3, 3] - T0[:, :3, 3], axis=-1)
    dr = se3.rotation_error(T1[..., :3, :3], np.broadcast_to(T0[:, :3, :3], T1[..., :3, :3].shape))
    return {"legs_rms_m": float(np.sqrt(np.mean(dl**2))), "pos_rms_m": float(np.sqrt(np.mean(dp**2))),
            "rot_rms_rad": float(np.sqrt(np.mean(dr**2))), "samples": n,
            "legs_sd_per_leg_m": [float(x) for x in np.sqrt(np.mean(dl**2, axis=(0, 1)))]}


def explain_pose(geom, data: Dataset, j: int) -> dict:
    """The single reading of pose ``j`` whose correction best explains its leg residuals."""
    assert data.T_M_T is not None   # the Solidworks poses are full poses
    T = data.T_M_T[j:j + 1]
    base_rms = float(np.sqrt(np.mean((K.leg_lengths(geom, data.q[j:j + 1], T) - data.legs[j:j + 1]) ** 2)))
    best: dict[str, Any] | None = None
    for k, name in enumerate(READINGS):
        def f(x, k=k):
            q = data.q[j:j + 1].copy()
            legs = data.legs[j:j + 1].copy()
            if k < 4:
                q[0, k] += x[0]
            else:
                legs[0, k - 4] += x[0]
            return (K.leg_lengths(geom, q, T) - legs).ravel()

        s = least_squares(f, [0.0])
        rms = float(np.sqrt(np.mean(s.fun**2)))
        if best is None or rms < best["rms_after_m"]:
            angle = name in ("q3", "q4")
            best = {"reading": name, "correction": float(s.x[0]), "unit": "rad" if angle else "m",
                    "rms_before_m": base_rms, "rms_after_m": rms}
    assert best is not None   # READINGS is not empty
    c = best["correction"]
    shown = f"{np.degrees(c):+.3f} deg" if best["unit"] == "rad" else f"{c * 1e3:+.3f} mm"
    pose = int(data.extra["pose"][j]) if "pose" in data.extra else j + 1
    best["explained"] = best["rms_after_m"] < 0.5 * best["rms_before_m"]
    if best["explained"]:
        best["text"] = (f"pose {pose}: a reading error {best['reading']} {shown} explains it (leg rms "
                        f"{best['rms_before_m'] * 1e3:.3f} -> {best['rms_after_m'] * 1e3:.4f} mm)")
    else:
        best["text"] = (f"pose {pose}: leg rms {best['rms_before_m'] * 1e3:.3f} mm; no single reading explains it "
                        f"(best: {best['reading']} {shown} -> {best['rms_after_m'] * 1e3:.4f} mm)")
    return best


def thesis_errors(data: Dataset, path: Path = THESIS_TABLES_PATH) -> dict:
    """The thesis' own before/after errors on the verification poses (Tables 14-15 vs 11-12)."""
    lines = [ln for ln in Path(path).read_text().splitlines() if ln and not ln.startswith("#")]
    raw = np.genfromtxt(lines, delimiter=",", names=True)
    poses = raw["pose"].astype(int)
    absent = [int(p) for p in poses if not np.any(data.extra["pose"] == p)]
    if absent:
        from iwr_calib.errors import InputError

        raise InputError(f"{data.source}: column pose: the thesis' verification pose {absent[0]} (Tables 14-15) "
                         "is not in the data")
    idx = np.array([int(np.nonzero(data.extra["pose"] == p)[0][0]) for p in poses])
    legs_meas = data.legs[idx] * 1e3
    out = {}
    for tag in ("b", "a"):
        d = np.column_stack([raw[f"d{i}_{tag}"] for i in range(1, 7)])
        out[f"legs_{tag}_m"] = (d * 1e-3).tolist()   # as printed (Table 14), in Table 11's leg order
        leg_err = d - legs_meas
        if tag == "a":
            leg_err_fixed = leg_err.copy()
            # pose 45 d5 "after" 556.13 is a typo for about 516.13 (data README)
            j45 = int(np.nonzero(poses == 45)[0][0])
            leg_err_fixed[j45, 4] -= 40.0
        else:
            leg_err_fixed = leg_err
        pos = np.column_stack([raw[f"{k}_{tag}"] for k in ("x", "y", "z")]) * 1e-3
        from iwr_calib.measure.wires import euler_zyx_to_matrix

        R = euler_zyx_to_matrix(np.column_stack([raw[f"{k}_{tag}"] for k in ("phi", "theta", "psi")]))
        printed_p = np.column_stack([data.extra[f"thesis_{k}"][idx] for k in ("x", "y", "z")])
        printed_R = euler_zyx_to_matrix(np.column_stack([data.extra[f"thesis_{k}"][idx] for k in ("phi", "theta", "psi")]))
        dp = np.linalg.norm(pos - printed_p, axis=1)
        dr = se3.rotation_error(R, printed_R)
        out["before" if tag == "b" else "after"] = {
            "legs_rms_m": float(np.sqrt(np.mean(leg_err_fixed**2)) * 1e-3),
            "legs_max_m": float(np.max(np.abs(leg_err_fixed)) * 1e-3),
            "pos_rms_m": float(np.sqrt(np.mean(dp**2))), "pos_max_m": float(np.max(dp)),
            "rot_rms_rad": float(np.sqrt(np.mean(dr**2))), "rot_max_rad": float(np.max(dr)),
            "legs_per_pose_m": (leg_err_fixed * 1e-3).tolist(), "pos_per_pose_m": dp.tolist()}
    out["poses"] = poses.tolist()
    return out


@dataclass
class SolidworksResult:
    """All numbers of the reproduction (SI); ``to_dict()`` is JSON-ready."""

    noise_floor: dict
    identifiability: dict
    calibration: Calibration
    base_xyz_m: list
    base_rotation_rad: float
    outliers: list
    before: dict
    after: dict
    thesis: dict
    per_pose: dict = field(default_factory=dict)
    errors: dict = field(default_factory=dict)   # validate.pose_errors before/after (verification poses)

    def to_dict(self) -> dict:
        from iwr_calib.files import json_ready

        return json_ready({"noise_floor": self.noise_floor, "identifiability": self.identifiability,
                         "measurement_frame_offset_m": self.base_xyz_m,
                         "measurement_frame_rotation_rad": self.base_rotation_rad, "outliers": self.outliers,
                         "before": self.before, "after": self.after,
                         "thesis": {k: v for k, v in self.thesis.items()}, "per_pose": self.per_pose,
                         "fit": self.calibration.fit})


def reproduce(robot=None, data: Dataset | None = None, *, model: str = "full", prior="tolerances",
              noise: Noise | None = None, mc_samples: int = 200) -> SolidworksResult:
    """Identify on poses 1-25, verify on 26-45 (see the module docstring)."""
    from iwr_calib.model.robot import load_robot

    robot = robot or load_robot("iwr")
    data = data or load_solidworks(robot=robot)
    sets = data.extra["set"]
    ident = np.nonzero(sets == "identification")[0]
    ver = np.nonzero(sets == "verification")[0]
    assert data.position is not None   # the Solidworks poses are full poses
    base0 = register_base(robot.geometry, data.q[ident], data.legs[ident], data.position[ident])
    floor = noise_floor(robot.geometry.copy(base=base0), data, data.wires, n=mc_samples) \
        if data.wires is not None else {}
    noise = noise or Noise(leg=floor.get("legs_rms_m", 1e-5), position=floor.get("pos_rms_m", 2e-5),
                           rotation=max(floor.get("rot_rms_rad", 1e-4), 1e-6))
    cal = calibrate(robot, data.subset(ident), model=model, noise=noise, prior=prior)
    ident_summary = cal.identifiability.to_dict()
    ident_summary["joints_never_moved"] = [f"q{k + 1}" for k in range(4) if np.ptp(data.q[:, k]) == 0]
    ident_summary.pop("singular_values", None)
    outlier_rows = {o["row"] for o in cal.outliers}
    sub = data.subset(ident)
    outliers = []
    for j in range(sub.n):
        if int(sub.rows[j]) in outlier_rows:
            o = next(o for o in cal.outliers if o["row"] == int(sub.rows[j]))
            o = dict(o, pose=int(sub.extra["pose"][j]), explanation=explain_pose(cal.geometry, sub, j))
            outliers.append(o)
    keep = np.array([int(r) not in outlier_rows for r in sub.rows])
    assert sub.position is not None
    base_before = register_base(robot.geometry, sub.q[keep], sub.legs[keep], sub.position[keep])
    dv = data.subset(ver)
    e_before = pose_errors(robot.geometry.copy(base=base_before), dv)
    e_after = pose_errors(cal.geometry, dv)
    per_pose = {"pose": dv.extra["pose"].astype(int).tolist(),
                "legs_before_m": e_before["legs"].tolist(), "legs_after_m": e_after["legs"].tolist(),
                "pos_before_m": e_before["position"].tolist(), "pos_after_m": e_after["position"].tolist(),
                "rot_before_rad": e_before["rotation"].tolist(), "rot_after_rad": e_after["rotation"].tolist(),
                "pos_vec_before_m": e_before["position_vectors"].tolist(),
                "pos_vec_after_m": e_after["position_vectors"].tolist()}
    b = cal.geometry.base
    return SolidworksResult(noise_floor=floor, identifiability=ident_summary, calibration=cal,
                            base_xyz_m=b[:3, 3].tolist(), base_rotation_rad=float(np.linalg.norm(se3.log3(b[:3, :3]))),
                            outliers=outliers, before=summarize(e_before), after=summarize(e_after),
                            thesis=thesis_errors(data), per_pose=per_pose,
                            errors={"before": e_before, "after": e_after})


def comparison_table(res: SolidworksResult) -> str:
    """Side-by-side text table (mm, degrees): thesis before/after, ours before/after, floor."""
    th = res.thesis
    rows = [("RMS leg error (mm)", "legs_rms_m", 1e3), ("Max. leg error (mm)", "legs_max_m", 1e3),
            ("RMS position (mm)", "pos_rms_m", 1e3), ("Max. position (mm)", "pos_max_m", 1e3),
            ("RMS orientation (deg)", "rot_rms_rad", np.degrees(1.0)), ("Max. orientation (deg)", "rot_max_rad", np.degrees(1.0))]
    floor_key = {"legs_rms_m": "legs_rms_m", "pos_rms_m": "pos_rms_m", "rot_rms_rad": "rot_rms_rad"}
    lines = [f"{'verification poses 26-45':26s} {'thesis before':>13s} {'thesis after':>12s} {'ours before':>11s} "
             f"{'ours after':>10s} {'noise floor':>11s}"]
    for label, key, f in rows:
        fl = res.noise_floor.get(floor_key.get(key, ""), None)
        lines.append(f"{label:26s} {th['before'][key] * f:13.4f} {th['after'][key] * f:12.4f} "
                     f"{res.before[key] * f:11.4f} {res.after[key] * f:10.4f} "
                     f"{(fl * f) if fl is not None else float('nan'):11.4f}")
    return "\n".join(lines)


def run_solidworks(data=None, out_dir="out/solidworks", model="full", force=False, as_json=False) -> int:
    """The ``iwr-calib solidworks`` command: print the comparison, write JSON (and plots)."""
    from iwr_calib.calibrate.calfile import save_calibration
    from iwr_calib.files import atomic_write_text, check_output_path
    from iwr_calib.model.robot import load_robot

    robot = load_robot("iwr")
    ds = load_solidworks(data, robot=robot)
    out = Path(out_dir)
    files = {"json": out / "solidworks.json", "cal": out / "solidworks_cal.json",
             "legs": out / "legs_before_after.png", "position": out / "position_before_after.png",
             "orientation": out / "orientation_before_after.png"}
    for f in files.values():
        check_output_path(f, force=force, inputs=[data or DATA_PATH])
    res = reproduce(robot, ds, model=model)
    d = res.to_dict()
    atomic_write_text(files["json"], json.dumps(d, indent=1) + "\n", force=force)
    save_calibration(res.calibration, files["cal"], force=force, inputs=[data or DATA_PATH])
    from iwr_calib.present.plots import plot_pose_errors

    labels = res.per_pose["pose"]
    for quantity, figs in (("legs", "25-26"), ("position", "29-30"), ("orientation", "27-28")):
        plot_pose_errors(res.errors["before"], res.errors["after"], quantity=quantity, labels=labels,
                         title=f"Solidworks verification poses 26-45 (thesis Figs. {figs})", path=files[quantity],
                         force=force)
    if as_json:
        print(json.dumps(d, indent=1))
        return 0
    off = np.array(res.base_xyz_m) * 1e3
    print("Solidworks validation (thesis Ch. 5.3): identify on poses 1-25, verify on 26-45, geometry 'iwr'")
    print(f"measurement frame {{w}} -> S offset: ({off[0]:.3f}, {off[1]:.3f}, {off[2]:.3f}) mm, "
          f"rotation {np.degrees(res.base_rotation_rad):.4f} deg")
    idl = res.identifiability
    print(f"identifiability (model {model}): rank {idl['rank']} of {idl['n_parameters']}; joints never moved: "
          f"{', '.join(idl['joints_never_moved']) or 'none'}")
    for o in res.outliers:
        print(f"outlier: {o['explanation']['text']}")
    print(comparison_table(res))
    for f in files.values():
        print(f"wrote {f}")
    return 0
