"""The planning problem of a robot: candidate configurations, per-pose information, predictions.

* :func:`~iwr_calib.plan.region.parse_region` (re-exported here) reads ``--exclude`` (``q1=0.1,q3=-0.2:0.2,q4``): readings held fixed or
  limited to a sub-range;
* :func:`candidate_configurations` samples commandable configurations (readings within the
  joint ranges and the leg stroke, the loops close from the home pose, the hexapod away from
  singular poses) with :func:`iwr_calib.model.workspace.sample_configurations`;
* :class:`Problem` holds, for candidates, kept (``fixed``) and held-out configurations, the
  whitened, column-scaled identification Jacobian blocks of the identifiable parameters
  (:mod:`iwr_calib.calibrate.objectives`, :mod:`iwr_calib.calibrate.identifiability`), and
  predicts the held-out position error of any set of poses from the linearised covariance.

Noise model: the measured tool poses carry the stated noise (position ``sigma_p`` in M, rotation
``sigma_r`` about the tool axes), the leg readings ``leg_noise`` (0 unless stated), as in
:func:`iwr_calib.iwr.simulation.simulate`.  The fit is the weighted least squares of
:func:`iwr_calib.calibrate.identify.calibrate` (weights 1/stated noise); when its residuals are
not white (inverse objective: pose noise seen through the leg Jacobian) the covariance is the
sandwich ``A^-1 (sum F_i^T C_i F_i) A^-1`` and the design uses the whitened blocks
``C_i^-1/2 F_i``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iwr_calib.calibrate import errormodels as EM
from iwr_calib.calibrate.identifiability import analyse
from iwr_calib.calibrate.objectives import Objective
from iwr_calib.errors import DataError, UserError
from iwr_calib.measure.dataset import Dataset, Noise
from iwr_calib.model import kinematics as K
from iwr_calib.model import se3
from iwr_calib.model.workspace import Configurations, WorkspaceLimits, sample_configurations
from iwr_calib.plan.engine import DesignProblem, scaled_blocks
from iwr_calib.plan.region import REGION_HELP, parse_region  # noqa: F401  (re-exported)

LEGS = ("l1", "l2", "l3", "l4", "l5", "l6")


def hexapod_condition(geometry, q: np.ndarray, T_M_T: np.ndarray) -> np.ndarray:
    """Condition numbers ``(N,)`` of the leg Jacobian d(legs)/d(twist of T), rotations scaled by the
    mean platform radius |B_i| (dimensionless; large near a singular hexapod pose)."""
    X = se3.inv(K.carriage_poses(geometry, q)) @ T_M_T
    J = K.platform_jacobian(geometry, X).copy()
    J[..., 3:] /= np.mean(np.linalg.norm(geometry.B, axis=1))
    return np.linalg.cond(J)


def candidate_configurations(robot, n: int, seed, *, region: dict | None = None,
                             limits: WorkspaceLimits = WorkspaceLimits(), max_condition: float = 20.0,
                             margin: float = 0.002) -> Configurations:
    """``n`` commandable configurations of the nominal robot (see the module docstring)."""
    ranges = dict(robot.ranges)
    for name, lim in (region or {}).items():
        ranges[name] = lim
    rng = np.random.default_rng(seed)
    g = robot.geometry
    parts, have = [], 0
    for _ in range(50):
        c = sample_configurations(g, ranges, max(n - have, 8) + 8, rng, limits=limits, margin=margin)
        ok = hexapod_condition(g, c.q, c.T_M_T) <= max_condition
        ok &= K.tool_poses(g, c.q, c.legs, raise_on_failure=False).converged   # closes from home
        parts.append(Configurations(q=c.q[ok], legs=c.legs[ok], T_M_T=c.T_M_T[ok]))
        have += int(ok.sum())
        if have >= n:
            break
    if have < n:
        raise DataError(f"only {have} of {n} sampled configurations are away from singular hexapod poses "
                        f"(condition number <= {max_condition:g}); widen the region or raise the bound")
    return Configurations(q=np.concatenate([p.q for p in parts])[:n], legs=np.concatenate([p.legs for p in parts])[:n],
                          T_M_T=np.concatenate([p.T_M_T for p in parts])[:n])


def _dataset(c: Configurations, targets=None) -> Dataset:
    """Noise-free measurements of configurations ``c``: their tool poses, or the declared targets."""
    if targets:
        from iwr_calib.measure.targets import observe

        return Dataset(q=c.q, legs=c.legs, targets=observe(c.T_M_T, tuple(targets)))
    return Dataset(q=c.q, legs=c.legs, T_M_T=c.T_M_T)


@dataclass
class Problem(DesignProblem):
    """The IWR's planning problem: :class:`~iwr_calib.plan.engine.DesignProblem` blocks of
    candidate, kept (``fixed``) and held-out configurations (see :func:`build_problem`)."""

    objective: str                 # "inverse" or "forward"
    position_only: bool
    noise: Noise
    leg_noise: float
    model: EM.ErrorModel
    candidates: Configurations
    fixed: Configurations
    heldout: Configurations
    targets: tuple | None = None


def _residual_covariance(problem_kind: str, position_only: bool, geometry, c: Configurations, noise: Noise,
                         leg_noise: float) -> np.ndarray | None:
    """Covariance ``(N, k, k)`` of the weighted residuals of poses ``c`` (None when it is the identity)."""
    X = se3.inv(K.carriage_poses(geometry, c.q)) @ c.T_M_T
    JX = K.platform_jacobian(geometry, X)                       # d legs / d twist of T (local)
    if problem_kind == "inverse":
        pose_var = np.r_[np.full(3, noise.position ** 2), np.full(3, noise.rotation ** 2)]
        C = np.einsum("nij,j,nkj->nik", JX, pose_var, JX) + leg_noise ** 2 * np.eye(6)
        return C / noise.leg ** 2
    if leg_noise == 0:
        return None
    D = np.linalg.inv(JX)                                        # twist of T per leg reading
    R = c.T_M_T[:, :3, :3]
    P = np.concatenate([R @ D[:, :3] / noise.position, D[:, 3:] / noise.rotation], axis=1)
    if position_only:
        P = P[:, :3]
    return np.eye(P.shape[1]) + leg_noise ** 2 * P @ np.swapaxes(P, 1, 2)


def _blocks(objective: str, position_only: bool, noise: Noise, em, c: Configurations, targets) -> np.ndarray:
    """Weighted identification Jacobian blocks ``(N, k, n_model)`` at the nominal robot (``targets``:
    the declared targets' rows, forward objective)."""
    obj = Objective(_dataset(c, targets), objective, noise,
                    position_only=position_only and objective == "forward" and not targets)
    return obj.jacobian(em, em.zero()).reshape(c.n, obj.per_pose, -1)


def _position_rows(targets) -> np.ndarray:
    """Rows of the position residuals in a pose's block: the tool's ``[0, 1, 2]`` or each target's."""
    if not targets:
        return np.arange(3)
    rows, j = [], 0
    for t in targets:
        rows += [j, j + 1, j + 2]
        j += t.dim
    return np.array(rows)


def build_problem(robot, candidates: Configurations, heldout: Configurations, *, fixed: Configurations | None = None,
                  model: str = "full", objective: str = "inverse", position_only: bool = False,
                  noise: Noise = Noise(), leg_noise: float = 0.0, targets=None, rtol: float = 1e-8) -> Problem:
    """Blocks and identifiable set of ``model`` on candidate, kept and held-out configurations.

    ``objective``: ``inverse`` (legs from measured full poses) or ``forward`` (measured poses, or
    positions with ``position_only``), as :func:`iwr_calib.calibrate.identify.calibrate` fits.
    ``targets``: the declared targets (:class:`iwr_calib.measure.targets.Target`; forward
    objective; None: the tool frame T itself is measured): their unknown placements are
    identified with the robot, known ones held, ``std`` ones enter as a prior; the held-out
    error is then that of the targets' positions.  The identifiable set is that of all
    candidates and kept poses together.
    """
    if objective == "inverse" and (position_only or targets):
        raise UserError("position-only measurements and declared targets need the forward objective")
    geometry = robot.geometry
    targets = tuple(targets) if targets else None
    if targets:
        from iwr_calib.measure.targets import with_targets

        geometry = with_targets(geometry, targets)
    em = EM.make_error_model(model, geometry, robot.config)
    fixed = fixed if fixed is not None else Configurations(np.zeros((0, 4)), np.zeros((0, 6)), np.zeros((0, 4, 4)))
    Fc = _blocks(objective, position_only, noise, em, candidates, targets)
    Ff = _blocks(objective, position_only, noise, em, fixed, targets) if fixed.n else np.zeros((0,) + Fc.shape[1:])
    known, std = [], np.full(em.n, np.inf)
    for t in targets or ():
        for j, p in enumerate(em.parameters):
            if p.element == t.name:
                if t.known:
                    known.append(j)
                elif t.std is not None:
                    std[j] = t.std[1] if p.unit == "rad" else t.std[0]
    ident = analyse(np.concatenate([Fc, Ff]).reshape(-1, em.n), em.parameters, rtol=rtol, fixed=known, order=EM.drop_preference)
    idx = np.array(ident.identifiable, dtype=int)
    scale = scaled_blocks(Fc[:, :, idx], candidates.n)
    prior = np.diag(1.0 / (std[idx] * scale) ** 2)            # scaled parameters; 0 where no prior
    Gh = _blocks("forward", True, noise, em, heldout, targets)[:, _position_rows(targets)]
    G = Gh[:, :, idx] * noise.position / scale
    Cc = _residual_covariance(objective, position_only, robot.geometry, candidates, noise, leg_noise)
    Cf = _residual_covariance(objective, position_only, robot.geometry, fixed, noise, leg_noise) if fixed.n else None
    if Cc is not None and Cf is None:
        Cf = np.zeros((0,) + Cc.shape[1:])
    return Problem(objective=objective, position_only=position_only or bool(targets), noise=noise, leg_noise=leg_noise,
                   model=em, identifiability=ident, idx=idx, scale=scale, candidates=candidates, fixed=fixed,
                   heldout=heldout, F=Fc[:, :, idx] / scale, C=Cc, Ff=Ff[:, :, idx] / scale, Cf=Cf, G=G,
                   prior=prior, targets=targets)
