"""A serial robot's ISO 9283 test plan: where its cube sits, and the joint readings of the five positions.

The family's part of ``iwr-calib iso9283 --plan`` (the cube's geometry and the search of its side
are :mod:`iwr_calib.metrology.iso_plan`, the same for every family).  All in M (the calibration's
measurement frame, or the robot's world frame for the nominal robot); the tip frame is the tool.

* **Candidates for the centre.**  :data:`SAMPLES` joint readings drawn uniformly within the joint
  ranges (:meth:`SerialRobot.limits`, seed :data:`SEED`: the plan is reproducible), each scored by
  the conditioning of its tip Jacobian: the ratio of the smallest to the largest singular value of
  the LOCAL frame Jacobian with its angular rows multiplied by ``L``, the RMS distance of the
  samples' tip positions from their mean (a length of the workspace's size, so metres and radians
  weigh alike); robots with fewer than six joints use the translational rows only.  The
  :data:`CANDIDATES` best-conditioned samples are the candidate centres: configurations far from
  every singularity, where a cube can grow in all directions.  Only samples whose tip is above the
  plane z = 0 of the robot's world frame (where a URDF robot stands, z up) are candidates, and the
  cube's positions and corners must stay above it (a floor-mounted robot's test stays off its
  table); a robot whose samples never reach above it (hung from a ceiling) has no such rule.
* **Centre, orientation and side.**  Each candidate's tip pose is a centre pose: the cube is
  centred at its tip position and every test pose keeps its tip orientation.  Without ``side``,
  the candidate with the largest cube (the five positions and the eight corners reachable, to
  1 cm; ties: the better conditioned); with ``side``, the best-conditioned candidate whose five
  positions and eight corners are reachable, else the first whose five positions are.
* **Readings.**  The inverse kinematics of the compensation capability
  (:func:`iwr_calib.serial.ik.serial_ik`: damped least squares within the joint limits), started
  at the candidate's own readings and without random restarts, so every position is reached
  from the centre's configuration by a continuous local solve: the five positions share one arm
  configuration (elbow, wrist and shoulder branches).  A robot with fewer than six joints cannot
  hold one orientation: its positions are solved alone and each test pose carries the orientation
  the model attains there (the plan then commands positions only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.errors import DataError
from iwr_calib.metrology.iso_plan import IsoPlan, Reach, Reached, iso_plan

__all__ = ["SAMPLES", "CANDIDATES", "SEED", "Candidate", "centre_candidates", "serial_reach", "iso_positions",
           "world_from_M"]

#: Joint readings sampled for the candidate centres.
SAMPLES = 256
#: Best-conditioned samples tried as the cube's centre.
CANDIDATES = 8
#: Seed of the sampling (the plan is reproducible).
SEED = 0


@dataclass
class Candidate:
    """A candidate centre: joint ``readings (n_joints,)``, the tip pose ``T (4, 4)`` in M and the
    conditioning ``score`` (smallest / largest singular value of the scaled tip Jacobian, in (0, 1])."""

    readings: np.ndarray
    T: np.ndarray
    score: float


def _full_pose(rob) -> bool:
    """Whether the robot can hold a tip orientation while its position moves (six joints or more)."""
    return rob.n_joints >= 6


def world_from_M(rob, cal) -> np.ndarray:
    """``T_W_M (4, 4)``: the measurement frame M in the robot's world frame (identity for the nominal robot,
    whose world frame is M)."""
    from iwr_calib.model import se3

    if cal is None:
        return np.eye(4)
    theta = np.asarray(cal.theta, dtype=float)[:rob.n_parameters]
    return se3.inv(rob.base_pose(theta, np.asarray(cal.base_registered, dtype=float)))


def _height(T_W_M: np.ndarray, p_M: np.ndarray) -> np.ndarray:
    """World z (m) of positions ``p_M (N, 3)`` given in M."""
    return np.asarray(p_M, dtype=float).reshape(-1, 3) @ T_W_M[2, :3] + T_W_M[2, 3]


def centre_candidates(rob, model, n: int = SAMPLES, keep: int = CANDIDATES, seed: int = SEED,
                      T_W_M: np.ndarray | None = None) -> tuple[list[Candidate], bool]:
    """The ``keep`` best-conditioned of ``n`` seeded samples of the joint ranges (module docstring), best first,
    and whether the floor rule holds (some samples' tips above the world plane z = 0: only those are
    candidates); ``model``: the calibrated or nominal ``pin.Model`` (world frame M), ``T_W_M`` M in the
    robot's world frame (default: the identity)."""
    import pinocchio as pin

    Q = rob.random_configurations(n, np.random.default_rng(seed))
    T = rob.target_poses(Q, model=model, tip=True)[:, -1]
    P = T[:, :3, 3]
    L = float(np.sqrt(np.mean(np.sum((P - P.mean(axis=0)) ** 2, axis=1))))
    above = _height(np.eye(4) if T_W_M is None else T_W_M, P) > 0
    floor = bool(above.any())
    data = model.createData()
    fid = model.getFrameId(rob.tool_frame)
    qc = rob.configuration(Q)
    full = _full_pose(rob)
    scores = np.zeros(n)
    for i in range(n):
        J = np.array(pin.computeFrameJacobian(model, data, qc[i], fid, pin.LOCAL)[:, rob.idx_v])
        J[3:] *= L
        s = np.linalg.svd(J if full else J[:3], compute_uv=False)
        k = min(J.shape[1], 6 if full else 3)
        scores[i] = s[k - 1] / s[0] if s[0] > 0 else 0.0
    if floor:
        scores[~above] = -1.0
    order = np.argsort(-scores, kind="stable")[:min(keep, int(np.count_nonzero(scores >= 0)))]
    return [Candidate(readings=Q[i].copy(), T=T[i].copy(), score=float(scores[i])) for i in order], floor


def serial_reach(rob, model, start: np.ndarray, T_W_M: np.ndarray | None = None) -> Reach:
    """``reach`` by :func:`~iwr_calib.serial.ik.serial_ik` from the joint readings ``start`` (no restarts);
    robots with fewer than six joints: positions only.  With ``T_W_M`` (the floor rule) a position below the
    world plane z = 0 is unreachable.  Reasons on demand (:func:`why_unreachable`)."""
    from iwr_calib.serial.ik import serial_ik, why_unreachable

    full = _full_pose(rob)

    def reach(T_M_T: np.ndarray) -> Reached:
        T = np.asarray(T_M_T, dtype=float).reshape(-1, 4, 4)
        q0 = np.tile(np.asarray(start, dtype=float), (len(T), 1))
        if full:
            cmd = serial_ik(rob, model, T, q0=q0, restarts=0)
        else:
            cmd = serial_ik(rob, model, p_desired=T[:, :3, 3], q0=q0, restarts=0)
        ok = np.asarray(cmd.converged, dtype=bool)
        z = None if T_W_M is None else _height(T_W_M, T[:, :3, 3])
        if z is not None:
            ok = ok & (z >= 0)

        def explain(i: int) -> str:
            if z is not None and z[i] < 0:
                return f"{-z[i]:.3g} m below the plane z = 0 of the robot's world frame (its base)"
            return why_unreachable(rob, model, T[i] if full else T[i, :3, 3], cmd.q[i])

        return Reached(readings=cmd.q, reachable=ok, explain=explain)

    return reach


def iso_positions(rob, cal, side: float | None = None) -> IsoPlan:
    """The five ISO 9283 test poses of the calibrated (``cal``) or nominal serial robot and their joint readings
    (module docstring); ``side`` (m) default the largest cube that fits.  :class:`DataError` when no
    candidate centre has a cube (with ``side``: reaches the five positions); the best candidate's reason."""
    from iwr_calib.serial.prediction import model_of

    model = model_of(rob, cal)
    T_W_M = world_from_M(rob, cal)
    candidates, floor = centre_candidates(rob, model, T_W_M=T_W_M)
    best: IsoPlan | None = None
    fallback: IsoPlan | None = None
    first_error: DataError | None = None
    for cand in candidates:
        try:
            plan = iso_plan(serial_reach(rob, model, cand.readings, T_W_M if floor else None), cand.T, side)
        except DataError as err:
            first_error = first_error or err
            continue
        if side is not None:
            if plan.corners_reachable.all():
                best = plan
                break
            fallback = fallback or plan
        elif best is None or plan.side > best.side:
            best = plan
    best = best or fallback
    if best is None:
        assert first_error is not None          # every candidate failed
        raise first_error
    if not _full_pose(rob):                      # the orientation the model attains at each position
        best.poses[:, :3, :3] = rob.target_poses(best.readings, model=model, tip=True)[:, -1, :3, :3]
        best.orientation = False
    where = " above the base plane" if floor else ""
    best.how = (f"of the {CANDIDATES} best-conditioned of {SAMPLES} seeded joint samples{where}, the one with the "
                "largest cube; its tip orientation" if side is None else
                f"the best-conditioned of {SAMPLES} seeded joint samples{where} that reaches the cube; its tip "
                "orientation")
    return best
