"""Why our Tables 2, 3, 4, 5 and 8 differ from the thesis', by computation (``iwr-calib thesis``).

* **Table 2** prints 38 of its 100 simulated poses (rows 1-37 and 100; ``data/thesis_table2.csv``).
  :func:`table2_legs` computes their leg lengths by inverse kinematics (nominal robot, tool pose
  ``0T5`` in {0} = S, ZYX Euler angles as in Ch. 5): the poses were drawn independently of the
  carriage readings and most legs lie far outside the 350-600 mm stroke, so the robot cannot
  reach them.  We draw reachable poses instead (:mod:`iwr_calib.model.workspace`).
* **Tables 5 and 8** (laser-tracker noise): :func:`pose_effect` calibrates the same model on
  Table 2's printed poses and on as many of our reachable poses, with the same noise (seeded),
  and compares linearised standard deviations and errors: the widely spread, unreachable poses
  determine the lengths an order of magnitude better, which is the thesis' smaller length errors.
* **Tables 3 and 5, standard deviations**: :func:`thesis_sd_scale` divides the thesis' printed
  standard deviations by the linearised ones on its own (Table 2) poses with its stated noise.
  The factor is the same for lengths (mm) and angles (rad), so it is no unit slip: the thesis'
  deviations are those of a noise about 1/factor times smaller than stated.
* **Tables 3, 4 and 5 against each other**: :func:`std_ratios`.  Table 3 is dh54 (no noise) and
  Table 5 dh36 (noise): different models, their ratios spread widely.  The like-for-like pair is
  Table 4 (dh36, no noise) against Table 5 (dh36, noise): one factor on every row, so the printed
  deviations do depend on the noise (by a factor the stated noise does not explain: without noise
  a posterior has no width at all).

All values SI (m, rad) unless a key ends in ``_mm``/``_deg``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from iwr_calib.model.config import DATA_DIR

__all__ = ["TABLE2_PATH", "load_table2", "table2_legs", "pose_effect", "thesis_sd_scale", "std_ratios",
           "explanations"]

TABLE2_PATH = DATA_DIR / "thesis_table2.csv"
_DEG = math.pi / 180

#: Thesis Table 5 (dh36, laser-tracker noise): name -> (assumed, posterior mean, std); mm / deg, std in mm / rad
#: (None: exponent lost in the transcription).
THESIS_TABLE5 = {
    "link1.dh.alpha": (0.0782, 0.077859, 2.3614e-8), "link2.dh.alpha": (0.0571, 0.057234, 2.699e-8),
    "link3.dh.alpha": (-0.048, -0.04781, None), "link4.dh.alpha": (0.0417, 0.041479, 2.3256e-8),
    "link3.dh.a": (-0.2164, -0.21465, 9.0571e-6), "link4.dh.a": (-0.4451, -0.4450, 1.0434e-5),
    "link3.dh.d": (0.1681, 0.17487, 2.6985e-5), "link4.dh.d": (-0.3857, -0.3856, 1.4193e-5),
    "link1.dh.theta": (0.0213, 0.021623, 2.5993e-8), "link2.dh.theta": (0.0794, 0.079532, 1.2297e-8),
    "link3.dh.theta": (0.0464, 0.046937, 3.2475e-8), "link4.dh.theta": (0.0345, 0.034722, None),
    "B1.point.x": (0.0581, 0.061509, 2.6428e-5), "B1.point.y": (-0.0648, -0.065029, 1.3881e-5),
    "B1.point.z": (0.0717, 0.069514, 1.2575e-5), "B2.point.x": (0.0847, 0.088151, 2.6055e-5),
    "B2.point.y": (-0.0478, -0.047026, 1.2997e-5), "B2.point.z": (0.0324, 0.030068, 1.1668e-5),
    "B3.point.x": (-0.0139, -0.010355, 2.6603e-5), "B3.point.y": (-0.0266, -0.025498, 1.4205e-5),
    "B3.point.z": (-0.0281, -0.030009, 9.9522e-6), "B4.point.x": (-0.0594, -0.056781, 2.8328e-5),
    "B4.point.y": (0.0375, 0.038118, 1.3413e-5), "B4.point.z": (0.0088, 0.007394, 1.0058e-5),
    "B5.point.x": (0.0228, 0.024621, 2.9881e-5), "B5.point.y": (-0.0566, -0.055924, 1.0115e-5),
    "B5.point.z": (-0.0368, -0.037492, 1.0006e-5), "B6.point.x": (-0.0638, -0.060853, 2.804e-5),
    "B6.point.y": (-0.0087, -0.008302, 1.0275e-5), "B6.point.z": (-0.0736, -0.07438, 9.5351e-6),
    "l1.offset": (-0.3794, -0.38249, 1.5735e-5), "l2.offset": (-0.0895, -0.092193, 1.3539e-5),
    "l3.offset": (0.1650, 0.16235, 1.3171e-5), "l4.offset": (-0.3048, -0.3082, 1.6392e-5),
    "l5.offset": (0.3233, 0.31997, 1.6464e-5), "l6.offset": (0.0774, 0.074825, 1.3081e-5)}
#: Thesis Table 4 (dh36, no noise), posterior standard deviations as printed (mm / rad), all 36 rows.
THESIS_TABLE4_SD = {
    "link1.dh.alpha": 2.2777e-9, "link2.dh.alpha": 2.7999e-9, "link3.dh.alpha": 2.6991e-9, "link4.dh.alpha": 2.3243e-9,
    "link3.dh.a": 8.8467e-7, "link4.dh.a": 1.039e-6, "link3.dh.d": 2.613e-6, "link4.dh.d": 1.4035e-6,
    "link1.dh.theta": 2.6084e-9, "link2.dh.theta": 1.2234e-9, "link3.dh.theta": 3.2017e-9, "link4.dh.theta": 1.6873e-9,
    "B1.point.x": 2.5743e-6, "B1.point.y": 1.362e-6, "B1.point.z": 1.3075e-6, "B2.point.x": 2.5714e-6,
    "B2.point.y": 1.3262e-6, "B2.point.z": 1.1825e-6, "B3.point.x": 2.6619e-6, "B3.point.y": 1.4087e-6,
    "B3.point.z": 9.956e-7, "B4.point.x": 2.8469e-6, "B4.point.y": 1.3211e-6, "B4.point.z": 9.9319e-7,
    "B5.point.x": 2.982e-6, "B5.point.y": 1.0043e-6, "B5.point.z": 1.0054e-6, "B6.point.x": 2.7734e-6,
    "B6.point.y": 1.03e-6, "B6.point.z": 9.6405e-7, "l1.offset": 1.584e-6, "l2.offset": 1.372e-6,
    "l3.offset": 1.3435e-6, "l4.offset": 1.6412e-6, "l5.offset": 1.5983e-6, "l6.offset": 1.3004e-6}
#: The two standard deviations of Table 5 whose exponent the transcribed thesis lost, as Publication 6,
#: Table 3 (the same table) prints them (rad).
PUBLICATION6_TABLE3_SD = {"link3.dh.alpha": 2.697e-8, "link4.dh.theta": 1.6977e-8}
#: Thesis Table 3 (dh54, no noise), standard deviations of the identifiable DH rows (mm / rad).
THESIS_TABLE3_SD = {"link1.dh.alpha": 2.352e-8, "link2.dh.alpha": 3.1528e-9, "link3.dh.a": 2.2333e-5,
                    "link3.dh.d": 2.7881e-5, "link1.dh.theta": 2.6166e-8, "link2.dh.theta": 2.2173e-8,
                    "link3.dh.theta": 4.8552e-8}
#: Thesis Table 8, hexapod errors identified with noise (mm; a5i xyz, bti xyz, d1..d6; item 34 printed
#: -0.620393, a misplaced decimal point).
THESIS_TABLE8_NOISE = (
    -0.0596501, 0.0693789, 0.0930406, 0.0479849, -0.0961375, -0.0724037, 0.0192319, 0.0128637, -0.0264649,
    -0.077656, -0.100211, 0.0057957, 0.0579317, -0.0487524, 0.0309625, -0.0118311, 0.0727291, 0.02563,
    0.0636969, -0.065743, 0.0688051, 0.0868672, -0.0497133, 0.0325399, -0.0171407, -0.0277242, -0.0392927,
    -0.0623811, 0.0326712, 0.000425282, 0.0222086, -0.0616722, -0.0416378, -0.0620393,
    -0.00470459, -0.0752284, -0.382394, -0.0897172, 0.16719, -0.302824, 0.319244, 0.0781733)


def load_table2(path: str | Path = TABLE2_PATH) -> tuple[np.ndarray, np.ndarray]:
    """Table 2's printed rows: readings ``q (N, 4)`` (m, m, rad, rad) and tool poses ``T (N, 4, 4)`` in {0} (m)."""
    from iwr_calib.measure.wires import euler_zyx_to_matrix

    lines = [ln for ln in Path(path).read_text().splitlines() if ln and not ln.startswith("#")]
    raw = np.genfromtxt(lines, delimiter=",", names=True)
    q = np.column_stack([raw["d1"] * 1e-3, raw["d2"] * 1e-3, raw["theta3"], raw["theta4"]])
    T = np.tile(np.eye(4), (len(q), 1, 1))
    T[:, :3, :3] = euler_zyx_to_matrix(np.column_stack([raw["phi"], raw["theta"], raw["psi"]]))
    T[:, :3, 3] = np.column_stack([raw["x"], raw["y"], raw["z"]]) * 1e-3
    return q, T


def _truth(robot, model: str):
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.presets import thesis_errors

    em = EM.make_error_model(model, robot.geometry, robot.config)
    theta = thesis_errors(em)
    return em, theta, em.geometry(theta)


def table2_legs(robot, model: str = "dh36") -> dict:
    """Leg lengths (m) of Table 2's printed poses on the robot with the thesis' preset errors."""
    from iwr_calib.model import kinematics as K

    q, T = load_table2()
    legs = K.leg_lengths(_truth(robot, model)[2], q, T)
    lo, hi = robot.ranges["l1"]
    return {"n_poses": len(q), "n_legs": int(legs.size), "min_m": float(legs.min()), "max_m": float(legs.max()),
            "in_stroke": int(((legs >= lo) & (legs <= hi)).sum()), "stroke_m": [lo, hi],
            "poses_all_in_stroke": int(np.all((legs >= lo) & (legs <= hi), axis=1).sum())}


def _stats(cal, em, theta) -> dict:
    length = np.array([p.unit == "m" for p in em.parameters])
    angle = np.array([p.unit == "rad" for p in em.parameters])
    err = cal.theta - theta

    def rms(x):
        return float(np.sqrt(np.mean(x ** 2))) if len(x) else None

    return {"std_length_m": rms(cal.std[length]), "std_angle_rad": rms(cal.std[angle]),
            "err_length_m": rms(err[length]), "err_angle_rad": rms(err[angle]),
            "err_hexapod_m": rms(err[[p.kind in ("point", "offset") for p in em.parameters]])}


def pose_effect(robot, model: str, seed: int = 0) -> dict:
    """``model`` calibrated (LM, laser-tracker noise, seeded) on Table 2's printed poses and on as many
    of our reachable poses: RMS linearised std and RMS error of the length/angle parameters (SI)."""
    from iwr_calib.calibrate.identify import calibrate
    from iwr_calib.measure.dataset import LASER_TRACKER, Dataset
    from iwr_calib.iwr.simulation import add_noise, simulate
    from iwr_calib.model import kinematics as K

    em, theta, g_true = _truth(robot, model)
    q, T = load_table2()
    rng = np.random.default_rng(seed)
    thesis_poses = Dataset(q=q, legs=K.leg_lengths(g_true, q, T), T_M_T=add_noise(T, LASER_TRACKER, rng))
    ours = simulate(robot, model=model, errors="thesis", n_identification=len(q), n_validation=1,
                    noise=LASER_TRACKER, seed=seed).identification
    out: dict = {"model": model, "n_poses": len(q)}
    for name, data in (("table2", thesis_poses), ("ours", ours)):
        cal = calibrate(robot, data, model=model, noise=LASER_TRACKER, reject_outliers=False, register=False)
        out[name] = _stats(cal, em, theta)
        out[name]["legs_min_m"], out[name]["legs_max_m"] = float(data.legs.min()), float(data.legs.max())
        if name == "table2":
            out["_cal_table2"] = cal
    out["std_length_ratio"] = out["ours"]["std_length_m"] / out["table2"]["std_length_m"]
    return out


def thesis_sd_scale(cal_table2, em) -> dict:
    """Thesis Table 5 std / our linearised std on Table 2's poses (stated noise), per unit: median, min, max;
    and Table 5 std / Table 3 std for the identifiable DH rows (two models: dh36 with noise, dh54 without;
    :func:`std_ratios` compares the tables)."""
    names = [p.name for p in em.parameters]
    ratios: dict[str, list] = {"m": [], "rad": []}
    for name, (_, _, sd) in THESIS_TABLE5.items():
        if sd is not None:
            j = names.index(name)
            unit = em.parameters[j].unit
            ratios[unit].append(sd / (cal_table2.std[j] * (1e3 if unit == "m" else 1.0)))
    t53 = [float(THESIS_TABLE5[k][2] or np.nan) / v for k, v in THESIS_TABLE3_SD.items()]
    return {**{f"{u}_{f.__name__}": float(f(v)) for u, v in ratios.items() for f in (np.median, np.min, np.max)},
            "table5_over_table3_median": float(np.median(t53)), "table5_over_table3": [float(x) for x in t53]}


def std_ratios() -> dict:
    """Ratios of the thesis' printed standard deviations (Table 5 over Tables 4 and 3), per row and summarised.

    ``table5_over_table4``: the rows printed in both (34 in the thesis text; 36 with Publication 6's
    Table 3 for the two lost exponents).  ``table5_over_table3``: the 7 identifiable DH rows printed in
    the thesis' Table 3 text, and all rows of both tables that are identifiable in dh54 with
    Publication 6's Table 1 (the thesis' Table 3 in full).
    """
    from iwr_calib.thesis.publications import load_table

    t5 = {k: v[2] for k, v in THESIS_TABLE5.items() if v[2] is not None}
    t5_full = {**t5, **PUBLICATION6_TABLE3_SD}
    t3_full = {r["parameter"]: r["posterior_std"] for r in load_table("publication6_table1")}
    unidentifiable = [k for k in t3_full if k.startswith(("A", "link4"))]

    def summary(num: dict, den: dict, keys) -> dict:
        r = np.array([num[k] / den[k] for k in keys])
        return {"n": len(r), "median": float(np.median(r)), "min": float(r.min()), "max": float(r.max())}

    return {"table5_over_table4": summary(t5, THESIS_TABLE4_SD, t5),
            "table5_over_table4_with_publication6": summary(t5_full, THESIS_TABLE4_SD, t5_full),
            "table5_over_table3": summary(t5, THESIS_TABLE3_SD, [k for k in THESIS_TABLE3_SD if k in t5]),
            "table5_over_table3_with_publication6": summary(
                t5_full, t3_full, [k for k in t5_full if k in t3_full and k not in unidentifiable])}


def thesis_table5_errors() -> dict:
    """RMS of (posterior mean - assumed) in Table 5: lengths (m) and angles (rad)."""
    length = [m - a for k, (a, m, _) in THESIS_TABLE5.items() if not k.endswith(("alpha", "theta"))]
    angle = [m - a for k, (a, m, _) in THESIS_TABLE5.items() if k.endswith(("alpha", "theta"))]
    return {"err_length_m": float(np.sqrt(np.mean(np.square(length)))) * 1e-3,
            "err_angle_rad": float(np.sqrt(np.mean(np.square(angle)))) * _DEG}


def thesis_table8_error(robot) -> float:
    """RMS of (identified with noise - assumed) of the 42 hexapod errors of Table 8 (m)."""
    em, theta, _ = _truth(robot, "poe60")
    hexa = [j for j, p in enumerate(em.parameters) if p.kind in ("point", "offset")]
    return float(np.sqrt(np.mean((np.array(THESIS_TABLE8_NOISE) * 1e-3 - theta[hexa]) ** 2)))


def explanations(seed: int = 0) -> dict:
    """Everything above for ``thesis_dh``/``dh36`` (Tables 2, 3, 5) and ``iwr``/``poe60`` (Table 8); JSON-ready."""
    from iwr_calib.model.robot import load_robot

    dh, iwr = load_robot("thesis_dh"), load_robot("iwr")
    t5 = pose_effect(dh, "dh36", seed)
    em36 = _truth(dh, "dh36")[0]
    scale = thesis_sd_scale(t5.pop("_cal_table2"), em36)
    t8 = pose_effect(iwr, "poe60", seed)
    t8.pop("_cal_table2")
    return {"table2_legs": table2_legs(dh, "dh36"), "table5": t5, "table5_thesis": thesis_table5_errors(),
            "sd_scale": scale, "std_ratios": std_ratios(), "table8": t8,
            "table8_thesis_err_hexapod_m": thesis_table8_error(iwr), "seed": seed}
