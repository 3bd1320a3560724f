"""Publication 4's geometric error budget (Sec. 4, Figs. 5-6): the carriage's and the hexapod's shares
of the tool error at the tolerance limits, exactly and to first order.

Publication 4 (Wang, Pessi, Wu, Handroos, Fusion Eng. Des. 84 (2009)) propagates manufacturing
errors through the linearised model (its Eq. 18: ``dX = J3^-1 J4 dX0 + J3^-1 J5 dL + J3^-1 J6 dP1``,
carriage + hexapod) with |dL| = 0.5 mm (leg offsets), |dP1| = 0.1 mm (joint centres A_i, B_i),
|d alpha_i| = |d theta_i| = 0.1 deg and |d a_i| = |d d_i| = 0.5 mm (the 16 DH errors of its Table 1),
over 0 < d1 < 800 mm, 0 < d2 < 300 mm, 0 < theta3 < 180 deg, 0 < theta4 < 90 deg and platform
orientations 0-15 deg, 0-15 deg, 0-10 deg (Z-Y-X Euler), on the nominal geometry |a_i| = 328 mm,
|b_i| = 130 mm, a1 = 91 mm, a3 = 252 mm, a4 = 354 mm, d3 = 331 mm, d4 = 0.  It finds the carriage
"about 80 % of the whole errors" and the position errors "not greater than 10 mm".

:func:`error_budget` does this with our exact kinematics: robot ``thesis_dh`` with Publication 4's
a1 and d3, every error at its limit with a random sign (``robots`` sign patterns, each on ``poses``
random configurations in the paper's ranges; the platform position, which the paper does not give,
is the hexapod's centre at mid-stroke), the readings that put the NOMINAL robot at the desired tool
pose, and the pose the erroneous robot reaches with them (forward kinematics), for the carriage's
errors alone, the hexapod's alone and both; and to first order (central differences of the same
kinematics at zero error).  Geometric errors only (no stiffness).  Returns SI numbers and a figure.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Any

import numpy as np

__all__ = ["PUBLICATION4", "error_budget", "publication4_robot"]

MM, DEG = 1e-3, math.pi / 180
#: Publication 4's nominal values that differ from thesis_dh, its error limits and its ranges (SI).
PUBLICATION4: dict[str, Any] = {"a1": 0.091, "d3": 0.331,
                                "limits": {"leg": 0.5 * MM, "point": 0.1 * MM, "angle": 0.1 * DEG, "length": 0.5 * MM},
                                "ranges": {"q1": (0.0, 0.8), "q2": (0.0, 0.3), "q3": (0.0, math.pi),
                                           "q4": (0.0, math.pi / 2),
                                           "euler_zyx": ((0.0, 15 * DEG), (0.0, 15 * DEG), (0.0, 10 * DEG))}}


def publication4_robot():
    """``thesis_dh`` with Publication 4's a1 = 91 mm and d3 = 331 mm (its Sec. 4)."""
    from iwr_calib.model.robot import load_robot, load_robot_from_dict

    cfg = copy.deepcopy(load_robot("thesis_dh").config)
    cfg["name"], cfg["description"] = "publication4_dh", "thesis_dh with Publication 4's a1 = 91 mm, d3 = 331 mm"
    cfg["carriage"]["dh"][0]["a"] = PUBLICATION4["a1"]
    cfg["carriage"]["dh"][2]["d"] = PUBLICATION4["d3"]
    return load_robot_from_dict(cfg, source="publication4_dh")


def _mid_stroke_height(geom, lo: float, hi: float) -> float:
    """Height of the level, centred platform in H whose legs are at mid-stroke."""
    from scipy.optimize import brentq

    from iwr_calib.model import kinematics as K

    def f(z):
        X = np.eye(4)
        X[2, 3] = z
        return float(np.mean(K._legs_in_H(geom, X[None])[0])) - 0.5 * (lo + hi) - float(np.mean(geom.leg_offsets))

    return brentq(f, 0.05, 1.0)


def _geometries(em, dh_errors: np.ndarray, hexapod: np.ndarray):
    """Population geometries: the DH table plus ``dh_errors (P, 4, 4)``, hexapod errors ``(P, 42)``."""
    dh = np.asarray(em.dh) + dh_errors
    model = dataclasses.replace(em, dh=dh)
    theta = np.concatenate([np.zeros((len(dh), 12)), hexapod], axis=1)
    return model.geometry(theta)


def _pose_errors(T: np.ndarray, T_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from iwr_calib.model import se3

    dp = np.linalg.norm(T[..., :3, 3] - T_d[..., :3, 3], axis=-1)
    dr = np.linalg.norm(se3.log3(np.swapaxes(T_d[..., :3, :3], -1, -2) @ T[..., :3, :3]), axis=-1)
    return dp, dr


def _stats(x: np.ndarray) -> dict:
    return {"mean": float(np.mean(x)), "rms": float(np.sqrt(np.mean(x ** 2))), "max": float(np.max(x))}


def error_budget(robots: int = 20, poses: int = 100, seed: int = 0, figure: bool = True, scale: float = 1.0):
    """Publication 4's error budget: ``(numbers, figure)`` (figure None unless ``figure``).

    ``scale`` multiplies every error limit (1: the paper's; a small value checks the first order).

    ``numbers`` (SI) has, for ``position`` (m) and ``orientation`` (rad), the statistics over
    robots x poses of the tool error of the carriage's errors alone, the hexapod's alone and both
    (``exact`` and ``first_order``), the carriage's share (mean error of the carriage alone / mean
    error of the whole robot; and its share of the summed variances), and the largest difference
    between the exact and the first-order errors; plus the settings.
    """
    from iwr_calib.calibrate import errormodels as EM
    from iwr_calib.measure.wires import euler_zyx_to_matrix
    from iwr_calib.model import kinematics as K
    from iwr_calib.model import se3
    from iwr_calib.thesis.demo import limit_blas_threads

    robot = publication4_robot()
    em = EM.make_error_model("dh54", robot.geometry, robot.config)
    g0 = robot.geometry
    lim, rng_ = PUBLICATION4["limits"], PUBLICATION4["ranges"]
    rng = np.random.default_rng(seed)
    lo, hi = robot.ranges["l1"]
    z = _mid_stroke_height(g0, lo, hi)
    q = np.column_stack([rng.uniform(rng_[f"q{k}"][0], rng_[f"q{k}"][1], size=poses) for k in range(1, 5)])
    X = np.tile(np.eye(4), (poses, 1, 1))
    X[:, :3, :3] = euler_zyx_to_matrix(np.column_stack([rng.uniform(a, b, poses) for a, b in rng_["euler_zyx"]]))
    X[:, 2, 3] = z
    T_d = K.carriage_poses(g0, q) @ X                     # desired tool poses (nominal robot)
    legs = K.leg_lengths(g0, q, T_d)                      # the readings the nominal model commands
    # per-parameter limits: 16 DH errors (theta, d, a, alpha of links 1-4), A_i, B_i, leg offsets
    dh_lim = scale * np.tile([lim["angle"], lim["length"], lim["length"], lim["angle"]], (4, 1))
    hex_lim = scale * np.concatenate([np.full(36, lim["point"]), np.full(6, lim["leg"])])
    sign_dh = rng.choice([-1.0, 1.0], (robots, 4, 4))
    sign_hex = rng.choice([-1.0, 1.0], (robots, 42))
    zero_dh, zero_hex = np.zeros((robots, 4, 4)), np.zeros((robots, 42))
    out: dict = {"settings": {"robots": robots, "poses": poses, "seed": seed, "scale": scale, "platform_height_m": z,
                              "legs_m": [float(legs.min()), float(legs.max())], "stroke_m": [lo, hi],
                              "legs_in_stroke": float(np.mean((legs >= lo) & (legs <= hi)))}}
    with limit_blas_threads(1):
        exact = {}
        for part, dh_e, hex_e in (("carriage", sign_dh * dh_lim, zero_hex), ("hexapod", zero_dh, sign_hex * hex_lim),
                                  ("robot", sign_dh * dh_lim, sign_hex * hex_lim)):
            T = K.tool_poses(_geometries(em, dh_e, hex_e), q, legs, T_d).T_M_T           # (robots, poses, 4, 4)
            exact[part] = _pose_errors(T, T_d)
        # first order: central differences of the same kinematics in each of the 58 errors
        n_dh, n = 16, 58
        basis = np.eye(n)
        h = 1e-7
        pop = np.concatenate([basis * h, -basis * h])
        dh_p = pop[:, :n_dh].reshape(-1, 4, 4)
        T = K.tool_poses(_geometries(em, dh_p, pop[:, n_dh:]), q, legs, T_d).T_M_T
        tw = se3.log6(se3.inv(T_d)[None] @ T)                                            # (2n, poses, 6) in T
        J = (tw[:n] - tw[n:]) / (2 * h)                                                  # (n, poses, 6)
        delta = np.concatenate([(sign_dh * dh_lim).reshape(robots, -1), sign_hex * hex_lim], axis=1)
        first = {}
        for part, cols in (("carriage", slice(0, n_dh)), ("hexapod", slice(n_dh, n)), ("robot", slice(0, n))):
            e = np.einsum("rj,jpk->rpk", delta[:, cols], J[cols])                       # (robots, poses, 6)
            R = T_d[None, :, :3, :3]
            first[part] = (np.linalg.norm(np.einsum("rpij,rpj->rpi", np.broadcast_to(R, e.shape[:2] + (3, 3)),
                                                    e[..., :3]), axis=-1), np.linalg.norm(e[..., 3:], axis=-1))
    for k, quantity in enumerate(("position", "orientation")):
        res: dict = {}
        for name, d in (("exact", exact), ("first_order", first)):
            res[name] = {part: _stats(d[part][k]) for part in d}
            c, hx, r = (d[p][k] for p in ("carriage", "hexapod", "robot"))
            res[name]["carriage_share_of_mean"] = float(np.mean(c) / np.mean(r))
            res[name]["carriage_share_of_variance"] = float(np.mean(c ** 2) / (np.mean(c ** 2) + np.mean(hx ** 2)))
        res["first_order_vs_exact_max"] = float(np.max(np.abs(first["robot"][k] - exact["robot"][k])))
        out[quantity] = res
    fig = _figure(exact) if figure else None
    return out, fig


def _figure(exact: dict, n_show: int = 100):
    """Figs. 5-6 of Publication 4: position and orientation errors of carriage, hexapod and robot; sample i is
    configuration i on robot (sign pattern) i mod robots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), layout="constrained")
    for ax, k, unit, f in ((axes[0], 0, "mm", 1e3), (axes[1], 1, "deg", 180 / math.pi)):
        for part, style in (("carriage", "-"), ("hexapod", "--"), ("robot", ":")):
            e = exact[part][k]
            i = np.arange(min(n_show, e.shape[1]))
            y = e[i % e.shape[0], i] * f
            ax.plot(np.arange(1, len(y) + 1), y, style, lw=1, label="IWR" if part == "robot" else part)
        ax.set_xlabel("configuration")
        ax.set_ylabel(f"{'position' if k == 0 else 'orientation'} error ({unit})")
        ax.legend(fontsize=8)
    fig.suptitle("Publication 4, Figs. 5-6: tool error at the tolerance limits (random signs, exact kinematics)",
                 fontsize=9)
    return fig
