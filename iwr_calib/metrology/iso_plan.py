"""The ISO 9283 test positions: a cube in the workspace, its diagonal plane, and readings that reach them.

Geometry (ISO 9283): a cube of side S with edges along the axes of M, centred at ``c``.  P1 is the
centre; P2..P5 lie on the diagonal plane through the cube's edges parallel to x at
``(y, z) = -(S/2, S/2)`` and ``+(S/2, S/2)`` (the plane ``y - c_y = z - c_z``), each on a space
diagonal at 10 % of the diagonal's length from its corner: ``P = c + 0.8 (corner - c)``.  In order
around that rectangle, P2 and P4 (opposite corners) are the distance pair:

    P2 = c + 0.4 S (-1, -1, -1)   P3 = c + 0.4 S (+1, -1, -1)
    P4 = c + 0.4 S (+1, +1, +1)   P5 = c + 0.4 S (-1, +1, +1)

Every position has the orientation of the centre pose (ISO 9283 keeps the orientation of the test
poses; here the tool orientation at the centre the family chooses).

The robot enters through one callable, ``reach(T_M_T (N, 4, 4)) -> Reached`` (readings and
reachability per pose): :func:`iso_plan` is the same for every robot family.  The side: with
``side`` given, the five positions must be reachable (a one-line :class:`DataError` names the
first that is not; unreachable cube corners are only recorded: the job warns); without it, the largest side that
keeps the five positions and the eight corners reachable, to :data:`RESOLUTION` (found by doubling
from :data:`START_SIDE` and then bisection: the largest side found has a reachable cube and the
next step up does not; reachability is assumed to shrink with the side).  ISO 9283 asks for the
cube of largest volume in the part of the workspace most used.

Each family gives its centre pose and its ``reach`` (``RobotFamily.iso_positions``): the IWR in
:mod:`iwr_calib.iwr.iso` (carriage and legs by its compensation), serial robots in
:mod:`iwr_calib.serial.iso` (a well-conditioned configuration of the workspace, joints by the
inverse kinematics); ``docs/metrology.md`` says how each chooses its cube.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from iwr_calib.errors import DataError

__all__ = ["Reached", "IsoPlan", "iso_plan", "iso_positions", "cube_corners", "RESOLUTION", "START_SIDE", "MAX_SIDE",
           "FRACTION"]

#: Fraction of the space diagonal between a corner and its test position (ISO 9283: 10 %).
FRACTION = 0.1
#: Resolution (m) of the largest side found without ``side``.
RESOLUTION = 0.01
#: First side tried (m) when searching the largest cube.
START_SIDE = 0.1
#: Largest side tried (m).
MAX_SIDE = 10.0
#: Signs of P2..P5 relative to the centre (module docstring).
_SIGNS = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, 1], [-1, 1, 1]], dtype=float)
_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)


@dataclass
class Reached:
    """What a robot's ``reach`` callable returns for N desired tool poses: readings ``(N, k)``,
    ``reachable (N,)`` and ``reasons`` (text, or None where reachable); or, when a reason costs more
    than the solve, ``explain(i)`` that gives row i's on demand (only messages ask)."""

    readings: np.ndarray
    reachable: np.ndarray
    reasons: list = field(default_factory=list)
    explain: Callable[[int], str] | None = None

    def reason(self, i: int) -> str:
        """Why row ``i`` cannot be reached (a few words)."""
        if i < len(self.reasons) and self.reasons[i]:
            return str(self.reasons[i])
        return self.explain(i) if self.explain is not None else "unreachable"


Reach = Callable[[np.ndarray], Reached]


def iso_positions(centre, side: float) -> np.ndarray:
    """P1..P5 ``(5, 3)`` (m) of the cube of ``side`` centred at ``centre (3,)`` (module docstring)."""
    c = np.asarray(centre, dtype=float).reshape(3)
    return np.vstack([c, c + (1 - 2 * FRACTION) * (side / 2) * _SIGNS])


def cube_corners(centre, side: float) -> np.ndarray:
    """The 8 corners ``(8, 3)`` of the cube (edges along the axes)."""
    return np.asarray(centre, dtype=float).reshape(3) + (side / 2) * _CORNERS


def _poses(R: np.ndarray, points: np.ndarray) -> np.ndarray:
    T = np.zeros((len(points), 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = points
    T[:, 3, 3] = 1.0
    return T


@dataclass
class IsoPlan:
    """The five test poses ``poses (5, 4, 4)`` (P1..P5, in M), their ``readings (5, k)``, the cube's
    ``side`` (m) and corners, and whether the side was searched (``searched``) or given.

    ``orientation``: whether the orientation is commanded (the same at every position); False for a
    robot that cannot hold one (fewer than six joints): the poses then carry the orientation the
    model attains at each position.  ``how``: how the family chose the centre (a few words)."""

    poses: np.ndarray
    readings: np.ndarray
    side: float
    corners: np.ndarray
    corners_reachable: np.ndarray
    searched: bool
    orientation: bool = True
    how: str = ""

    @property
    def centre(self) -> np.ndarray:
        return self.poses[0, :3, 3]


def _fits(reach: Reach, R: np.ndarray, centre: np.ndarray, side: float) -> bool:
    pts = np.vstack([iso_positions(centre, side), cube_corners(centre, side)])
    return bool(np.all(reach(_poses(R, pts)).reachable))


def _largest_side(reach: Reach, R, centre, resolution: float, start: float, max_side: float) -> float:
    k_max = int(np.floor(max_side / resolution))
    k = max(1, min(int(round(start / resolution)), k_max))
    while not _fits(reach, R, centre, k * resolution):     # shrink the first guess
        if k == 1:
            return 0.0
        k = max(1, k // 2)
    lo, hi = k, None
    while hi is None:                                      # grow until it no longer fits
        nxt = min(2 * lo, k_max)
        if nxt == lo:
            return lo * resolution
        if _fits(reach, R, centre, nxt * resolution):
            lo = nxt
        else:
            hi = nxt
    while hi - lo > 1:                                     # bisection on multiples of the resolution
        mid = (lo + hi) // 2
        if _fits(reach, R, centre, mid * resolution):
            lo = mid
        else:
            hi = mid
    return lo * resolution


def iso_plan(reach: Reach, centre_pose, side: float | None = None, *, resolution: float = RESOLUTION,
             start: float = START_SIDE, max_side: float = MAX_SIDE) -> IsoPlan:
    """The five ISO 9283 test poses around ``centre_pose (4, 4)`` (in M) and the readings that reach them.

    ``reach``: the robot's inverse kinematics (``T_M_T (N, 4, 4) -> Reached``); ``side`` (m): the cube's
    side, default the largest that fits (module docstring).  :class:`DataError` when a position cannot be
    reached (with ``side``) or no cube of side ``resolution`` fits around the centre.  Corners out of
    reach (with ``side``) are only recorded in ``corners_reachable`` (the job warns).
    """
    T0 = np.asarray(centre_pose, dtype=float).reshape(4, 4)
    R, c = T0[:3, :3], T0[:3, 3]
    searched = side is None
    if side is None:
        side = _largest_side(reach, R, c, resolution, start, max_side)
        if side <= 0:
            first = reach(_poses(R, c[None]))
            why = first.reason(0) if not first.reachable[0] else "a corner or test position is not"
            raise DataError(f"no cube of side {resolution:g} m around the centre {np.round(c, 6).tolist()} m is "
                            f"reachable ({why})")
    elif not (np.isfinite(side) and side > 0):
        raise DataError(f"--side {side!r}: the cube's side must be a positive length in m")
    poses = _poses(R, iso_positions(c, side))
    got = reach(poses)
    bad = np.flatnonzero(~np.asarray(got.reachable, dtype=bool))
    if bad.size:
        i = int(bad[0])
        raise DataError(f"--side {side:g} m: P{i + 1} at {np.round(poses[i, :3, 3], 6).tolist()} m cannot be reached: "
                        f"{got.reason(i)}; give a smaller --side (without it the largest cube that fits is chosen)")
    corners = cube_corners(c, side)
    ok_corners = np.asarray(reach(_poses(R, corners)).reachable, dtype=bool)
    return IsoPlan(poses=poses, readings=np.asarray(got.readings, dtype=float), side=float(side), corners=corners,
                   corners_reachable=ok_corners, searched=searched)
