"""Measured targets in a measurement file: the columns ``xk,yk,zk[,qxk..qwk]`` grouped per target.

One implementation for every robot family (the targets contract of issue 11): target ``k`` has the
position columns ``xk,yk,zk`` (m, in the measurement frame M) and, for a *frame* target, the
orientation ``qxk,qyk,qzk,qwk`` (unit quaternion, scalar last); a plain ``x,y,z[,qx..qw]`` is
target 1.  A row either gives all of a target's cells or none (an empty group: the target was not
seen in that row).  :func:`target_groups` checks a header, :func:`read_targets` the rows.  The
declared targets of a ``--targets`` file are matched by :func:`iwr_calib.measure.load.target_data`.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from iwr_calib.errors import InputError
from iwr_calib.measure.csv_cells import _normalize_quaternions
from iwr_calib.model import se3

__all__ = ["PLAIN_TARGET", "TargetColumns", "drop_target1_copy", "is_target_column", "read_targets", "target1_copy",
           "target_groups"]

#: The plain pose columns, read as target 1 where a plain pose is not the tool (serial robots).
PLAIN_TARGET = re.compile(r"x|y|z|qx|qy|qz|qw")
_ANY = re.compile(r"(x|y|z|qx|qy|qz|qw)([1-9][0-9]*)?")
_POS, _ROT = ("x", "y", "z"), ("qx", "qy", "qz", "qw")
#: A measured point farther than this (m) from the instrument reads as millimetres taken for metres.
MAX_DISTANCE_M = 50.0


def is_target_column(name: str) -> bool:
    """True for ``xk..qwk`` (k >= 1) and the plain ``x..qw`` (target 1)."""
    return _ANY.fullmatch(name) is not None


def is_target_position(name: str) -> bool:
    """True for a target's position column (``x``, ``y``, ``z``, ``x2``, ...: a length, mm under
    ``--units mm-deg``), False for its quaternion (``qx..qw``, ``qx2``: unitless) and for other columns."""
    m = _ANY.fullmatch(name)
    return m is not None and m.group(1) in _POS


def target1_copy(names: Iterable[str]) -> dict[str, str]:
    """``{indexed: plain}`` when target 1 is written both ways with the same columns (``x,y,z[,qx..qw]``
    and ``x1,y1,z1[,qx1..qw1]``, as ``predict`` writes a plain measured point), else ``{}``.

    The indexed copy is checked against the plain columns row by row (:func:`drop_target1_copy`)
    and not read twice; a partial or different set of columns stays an error of :func:`target_groups`."""
    have = set(names)
    plain = [r for r in _POS + _ROT if r in have]
    indexed = [r for r in _POS + _ROT if f"{r}1" in have]
    if not plain or plain != indexed or not all(r in plain for r in _POS):
        return {}
    return {f"{r}1": r for r in plain}


def drop_target1_copy(src: str, cols: dict, rows: np.ndarray, copies: Mapping[str, str]) -> None:
    """Remove the indexed copy of target 1 from the parsed columns ``{name: (values, file index)}``
    after checking that it equals the plain columns in every row (to 1e-9 relative, empty cells
    alike); an :class:`InputError` names the first row and column where they differ."""
    for copy, plain in copies.items():
        a, b = cols[plain][0], cols.pop(copy)[0]
        same = np.isclose(a, b, rtol=1e-9, atol=1e-12) | (np.isnan(a) & np.isnan(b))
        if not np.all(same):
            i = int(np.argmin(same))
            raise InputError(f"{src}: row {rows[i]}: columns {plain} and {copy} are both target 1 but differ "
                             f"({a[i]!r} and {b[i]!r}); keep one")


def target_groups(src: str, names: Iterable[str]) -> dict[int, dict[str, str]]:
    """``{k: {role: column}}`` (roles ``x..qw``, k ascending) of the target columns among ``names``.

    :class:`InputError` naming the header when a target is given twice (``x`` and ``x1``), lacks a
    position column, or has some but not all of its quaternion columns."""
    groups: dict[int, dict[str, str]] = {}
    for name in names:
        m = _ANY.fullmatch(name)
        if not m:
            continue
        k, role = int(m.group(2) or 1), m.group(1)
        g = groups.setdefault(k, {})
        if role in g:
            raise InputError(f"{src}: header: target {k} is given twice ({g[role]!r} and {name!r}); keep one")
        g[role] = name
    for k, g in groups.items():
        sfx = "" if all(col == role for role, col in g.items()) else str(k)
        if not all(c in g for c in _POS):
            raise InputError(f"{src}: header: target {k} needs all of x{sfx},y{sfx},z{sfx} "
                             f"(has {', '.join(g.values())})")
        has_rot = [c in g for c in _ROT]
        if any(has_rot) and not all(has_rot):
            raise InputError(f"{src}: header: target {k} needs all of qx{sfx},qy{sfx},qz{sfx},qw{sfx} or none")
    return {k: groups[k] for k in sorted(groups)}


@dataclass(frozen=True)
class TargetColumns:
    """Targets per row: ``position (N, K, 3)`` m, ``quat (N, K, 4)`` unit, NaN where unseen (and for
    a point target's orientation); ``numbers`` the k of each target, ``kinds`` point | frame."""

    numbers: tuple[int, ...]
    kinds: tuple[str, ...]
    position: np.ndarray
    quat: np.ndarray

    @property
    def seen(self) -> np.ndarray:
        """``(N, K)``: target k measured in row n."""
        return np.all(np.isfinite(self.position), axis=-1)

    def rotation(self) -> np.ndarray:
        """``(N, K, 3, 3)`` rotations of the frame targets, NaN where unseen or a point."""
        N, K = self.position.shape[:2]
        R = np.full((N, K, 3, 3), np.nan)
        ok = np.all(np.isfinite(self.quat), axis=-1)
        if ok.any():
            R[ok] = se3.quat_to_matrix(self.quat[ok])
        return R


def read_targets(src: str, groups: Mapping[int, Mapping[str, str]], columns: Mapping[str, np.ndarray],
                 rows: np.ndarray) -> TargetColumns:
    """The targets of ``groups`` (:func:`target_groups`) from ``columns`` ``{name: (N,) float}``, SI
    (m), NaN for an empty cell; ``rows`` the file's row numbers (for messages).

    :class:`InputError` naming the row and column for a target whose cells are partly empty in a
    row, a point more than :data:`MAX_DISTANCE_M` away, or a quaternion that is zero or not of unit
    norm (within 1e-3; normalized otherwise)."""
    numbers = tuple(groups)
    kinds = tuple("frame" if "qx" in groups[k] else "point" for k in numbers)
    N, K = len(rows), len(numbers)
    pos = np.full((N, K, 3), np.nan)
    quat = np.full((N, K, 4), np.nan)
    first_partial: tuple[int, int, str, int] | None = None
    blocks = []
    for t, k in enumerate(numbers):
        g = groups[k]
        roles = _POS + (_ROT if kinds[t] == "frame" else ())
        block = np.column_stack([np.asarray(columns[g[r]], dtype=float) for r in roles]).reshape(N, len(roles))
        empty = np.isnan(block)
        partial = np.flatnonzero(empty.any(axis=1) & ~empty.all(axis=1))
        if partial.size:
            i = int(partial[0])
            cand = (i, t, g[roles[int(np.argmax(empty[i]))]], k)
            first_partial = cand if first_partial is None or cand < first_partial else first_partial
        blocks.append((t, g, block, ~empty.any(axis=1)))
    if first_partial is not None:
        i, _, name, k = first_partial
        raise InputError(f"{src}: row {rows[i]}, column {name}: empty cell (target {k} is seen in this row: fill all "
                         "its cells or none)")
    for t, g, block, seen in blocks:
        p = block[:, :3]
        far = np.flatnonzero(seen & np.any(np.abs(np.nan_to_num(p)) > MAX_DISTANCE_M, axis=1))
        if far.size:
            raise InputError(f"{src}: row {rows[far[0]]}, columns {g['x']},{g['y']},{g['z']}: more than "
                             f"{MAX_DISTANCE_M:g} m from the tracker; millimetres read as metres? (use --units mm-deg)")
        pos[seen, t] = p[seen]
        if kinds[t] == "frame" and seen.any():
            try:
                quat[seen, t] = _normalize_quaternions(src, block[seen, 3:], rows[seen])
            except InputError as err:        # name this target's columns, not plain qx,qy,qz,qw
                cols = ",".join(g[r] for r in _ROT)
                raise InputError(str(err).replace("columns qx,qy,qz,qw", f"columns {cols}")) from None
    return TargetColumns(numbers=numbers, kinds=kinds, position=pos, quat=quat)
