"""The thesis' own inconsistencies, each shown by a computation (``iwr-calib thesis``; values SI).

* :func:`conclusions_vs_table15`: Ch. 6 says the Solidworks calibration reached 0.3 deg and 0.12 mm;
  Table 15's "after" poses against Table 12's measured ones give other numbers;
* :func:`alpha_signs`: Tables 4-5 print alpha1 = -90 deg and alpha4 = +90 deg, Table 1 (and Table 3)
  +pi/2 and -pi/2: the two are different carriages, not the same one written twice;
* :func:`carriage_identifiable`: Ch. 3.2.2 counts 18 independent identifiable carriage parameters
  (He's 6r + 3t + 6 with no tip measurement); the identifiability analysis of the models on random
  full-pose data says how many there are and which are lost;
* :func:`frame_offset`: the Solidworks "before" frame offset, split into the thesis' deliberate 1 mm
  assembly error of q2 (along x of {w}) and the rest.
"""

from __future__ import annotations

import copy
import math

import numpy as np

__all__ = ["conclusions_vs_table15", "alpha_signs", "carriage_identifiable", "frame_offset", "CONCLUSIONS"]

#: Ch. 6: "the orientation error (0.3 deg) and position error (0.12 mm) after calibration" (Sec. 5.3).
CONCLUSIONS = {"rot_rad": 0.3 * math.pi / 180, "pos_m": 0.12e-3}


def conclusions_vs_table15(sw) -> dict:
    """Ch. 6's claim against Table 15's "after" (its poses vs Table 12's, verification poses 26-45)."""
    a = sw.thesis["after"]
    return {"claimed_rot_rad": CONCLUSIONS["rot_rad"], "claimed_pos_m": CONCLUSIONS["pos_m"],
            "table15_rot_rms_rad": a["rot_rms_rad"], "table15_rot_max_rad": a["rot_max_rad"],
            "table15_pos_rms_m": a["pos_rms_m"], "table15_pos_max_m": a["pos_max_m"]}


def alpha_signs(n_poses: int = 50, seed: int = 0) -> dict:
    """The carriage of Table 1 against the one with Tables 4-5's alpha1, alpha4 signs: the largest
    difference of the hexapod base H (position, m; rotation, rad) over random readings."""
    from iwr_calib.model import kinematics as K
    from iwr_calib.model import se3
    from iwr_calib.model.robot import load_robot, load_robot_from_dict

    robot = load_robot("thesis_dh")
    cfg = copy.deepcopy(robot.config)
    dh = cfg["carriage"]["dh"]
    table1 = (dh[0]["alpha"], dh[3]["alpha"])
    dh[0]["alpha"], dh[3]["alpha"] = -dh[0]["alpha"], -dh[3]["alpha"]
    cfg["name"] = "thesis_dh_tables45_signs"
    other = load_robot_from_dict(cfg, source="thesis_dh with Tables 4-5's alpha signs")
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(robot.ranges[f"q{k}"][0], robot.ranges[f"q{k}"][1], size=n_poses)
                         for k in range(1, 5)])
    H1, H2 = K.carriage_poses(robot.geometry, q), K.carriage_poses(other.geometry, q)
    return {"table1_alpha1_alpha4_rad": list(table1), "tables45_alpha1_alpha4_rad": [dh[0]["alpha"], dh[3]["alpha"]],
            "H_position_difference_max_m": float(np.max(np.linalg.norm(H1[:, :3, 3] - H2[:, :3, 3], axis=1))),
            "H_rotation_difference_max_rad": float(np.max(np.linalg.norm(
                se3.log3(np.swapaxes(H1[:, :3, :3], -1, -2) @ H2[:, :3, :3]), axis=1)))}


def carriage_identifiable(n_poses: int = 60, seed: int = 0) -> dict:
    """Identifiable carriage parameters of ``poe60`` (iwr), ``dh54`` (thesis_dh) and ``full`` (iwr) on random
    full-pose data (inverse objective): ``{model: {carriage, identifiable, lost: [names]}}``."""
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.calibrate.identifiability import analyse
    from iwr_calib.calibrate.objectives import LASER_TRACKER, Objective
    from iwr_calib.iwr.simulation import simulate
    from iwr_calib.model.robot import load_robot

    out = {}
    for model, name in (("poe60", "iwr"), ("dh54", "thesis_dh"), ("full", "iwr")):
        robot = load_robot(name)
        ex = simulate(robot, model=model, errors="none", n_identification=n_poses, n_validation=1, noise=None,
                      seed=seed)
        em = EM.make_error_model(model, robot.geometry, robot.config)
        ident = analyse(Objective(ex.identification, "inverse", LASER_TRACKER).jacobian(em, em.zero()), em.parameters)
        carriage = [j for j, p in enumerate(em.parameters) if p.kind in ("twist", "dh", "placement")
                    or (p.kind == "offset" and p.element.startswith("q"))]
        lost = [em.parameters[j].name for j in ident.dropped if j in carriage]
        out[model] = {"carriage": len(carriage), "identifiable": len(carriage) - len(lost), "lost": lost,
                      "rank": ident.rank, "n": em.n}
    return out


def frame_offset(sw, frame: dict) -> dict:
    """Our registered frame minus the thesis' nominal frame (m): the x part is the q2 assembly error."""
    d = np.array(sw.base_xyz_m) - np.array(frame["xyz_m"])
    return {"difference_m": d.tolist(), "norm_m": float(np.linalg.norm(d)), "x_m": float(d[0]),
            "rest_norm_m": float(np.linalg.norm(d[1:]))}
