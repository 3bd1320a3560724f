"""Measured targets: reflectors (points) and 6-DoF probes (frames) fixed to the platform.

A real instrument never sees the model's tool frame T: a laser tracker sees a reflector (SMR)
glued somewhere on the platform, a 6-DoF probe has its own frame.  Each :class:`Target` is
fixed to T (for a serial robot: to the tip frame) with a placement ``T_T_target`` (4x4, SI):

* ``point``: 3 unknowns (its position in T; the rotation part is unused, identity);
* ``frame``: 6 unknowns (its pose in T, perturbed by a right twist).

By default a target's placement is unknown and identified with the robot (nominal: T's origin,
or the CAD value given in the YAML); ``known: true`` fixes it; ``std`` (m, rad) puts a Gaussian
prior around the nominal placement.

Target YAML (``--targets FILE``)::

    targets:
      - name: target1          # CSV columns x1,y1,z1 (and qx1..qw1 for a frame); target1 also
        kind: point            #   reads plain x,y,z[,qx,qy,qz,qw]
        xyz: [0.10, 0.0, 0.05] # nominal position in T (m); frames also take quat: [qx, qy, qz, qw]
        known: false           # default false: identified with the robot
        std: [0.002, 0.01]     # optional prior std: position (m), rotation (rad)

Measured values per row: :class:`TargetData` (``NaN`` where a target was not seen).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from iwr_calib.errors import ConfigError
from iwr_calib.measure.observation import Sigmas, observe_targets
from iwr_calib.model import se3

KINDS = ("point", "frame")
_NAME = re.compile(r"target([1-9][0-9]*)")


@dataclass(frozen=True, eq=False)
class Target:
    """One measured target (see the module docstring); ``placement``: pose in T (4x4, m)."""

    name: str
    index: int
    kind: str
    placement: np.ndarray
    known: bool = False
    std: tuple[float, float] | None = None

    @property
    def dim(self) -> int:
        return 3 if self.kind == "point" else 6

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, "placement": {
            "xyz": [float(x) for x in self.placement[:3, 3]],
            "quat": [float(x) for x in se3.matrix_to_quat(self.placement[:3, :3])]},
            "known": bool(self.known), "std": None if self.std is None else [float(s) for s in self.std]}

    @staticmethod
    def from_dict(d: dict, where: str = "targets") -> "Target":
        return _target(d, where)


def default_target(index: int, kind: str) -> Target:
    """An unknown target ``target<index>`` at T's origin."""
    return Target(name=f"target{index}", index=index, kind=kind, placement=np.eye(4))


def _floats(v, n: int, where: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}: expected {n} numbers, got {v!r}") from None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ConfigError(f"{where}: expected {n} finite numbers, got {v!r}")
    return a


def _target(d, where: str) -> Target:
    if not isinstance(d, dict):
        raise ConfigError(f"{where}: each target is a mapping with name, kind, ...")
    unknown = set(d) - {"name", "kind", "xyz", "quat", "known", "std", "placement"}
    if unknown:
        raise ConfigError(f"{where}: unknown field(s) {', '.join(sorted(map(str, unknown)))} "
                          "(name, kind, xyz, quat, known, std)")
    name = d.get("name")
    m = _NAME.fullmatch(name) if isinstance(name, str) else None
    if m is None or not isinstance(name, str):
        raise ConfigError(f"{where}: name {name!r}: targets are named target1, target2, ... (CSV columns x1,y1,z1, ...)")
    kind = d.get("kind", "point")
    if kind not in KINDS:
        raise ConfigError(f"{where}.{name}: kind {kind!r} is not point or frame")
    src = d.get("placement", d)
    P = np.eye(4)
    if "xyz" in src:
        P[:3, 3] = _floats(src["xyz"], 3, f"{where}.{name}.xyz")
    if "quat" in src and kind == "point" and src is not d:
        src = {k: v for k, v in src.items() if k != "quat"}   # CAL.json writes identity quats for points
    if "quat" in src:
        if kind == "point":
            raise ConfigError(f"{where}.{name}: a point target has no orientation (quat); use kind: frame")
        q = _floats(src["quat"], 4, f"{where}.{name}.quat")
        if abs(np.linalg.norm(q) - 1) > 1e-3:
            raise ConfigError(f"{where}.{name}.quat: not a unit quaternion (norm {np.linalg.norm(q):.6g})")
        P[:3, :3] = se3.quat_to_matrix(q / np.linalg.norm(q))
    if np.linalg.norm(P[:3, 3]) > 5.0:
        raise ConfigError(f"{where}.{name}.xyz: {np.linalg.norm(P[:3, 3]):.3g} m from T; positions are in m")
    known = d.get("known", False)
    if not isinstance(known, bool):
        raise ConfigError(f"{where}.{name}.known: true or false, got {known!r}")
    std = d.get("std")
    if std is not None:
        s = _floats(std if isinstance(std, (list, tuple)) else [std, std], 2, f"{where}.{name}.std")
        if np.any(s <= 0) or s[0] > 1.0:
            raise ConfigError(f"{where}.{name}.std: positive [position m, rotation rad] expected, got {std!r}")
        std = (float(s[0]), float(s[1]))
    return Target(name=name, index=int(m.group(1)), kind=kind, placement=P, known=known, std=std)


def load_targets(path: str | Path) -> tuple[Target, ...]:
    """Read a target YAML (module docstring); :class:`ConfigError` naming the file and field."""
    import yaml

    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the targets file ({err.strerror})") from None
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML ({str(err).splitlines()[0]})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("targets"), list) or not doc["targets"]:
        raise ConfigError(f"{path}: expected a mapping with a non-empty list 'targets'")
    out = [_target(d, f"{path}: targets[{i}]") for i, d in enumerate(doc["targets"])]
    names = [t.name for t in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"{path}: target names repeat ({', '.join(names)})")
    return tuple(sorted(out, key=lambda t: t.index))


@dataclass
class TargetData:
    """Measured targets per row: ``position (N, K, 3)`` in M (m), ``rotation (N, K, 3, 3)``; NaN = unseen."""

    targets: tuple[Target, ...]
    position: np.ndarray
    rotation: np.ndarray

    @property
    def seen(self) -> np.ndarray:
        """``(N, K)``: target k measured in row n."""
        return np.all(np.isfinite(self.position), axis=-1)

    def subset(self, idx) -> "TargetData":
        return TargetData(self.targets, self.position[idx], self.rotation[idx])

    @property
    def per_pose(self) -> int:
        return sum(t.dim for t in self.targets)


def with_targets(geom, targets: tuple[Target, ...]):
    """``geom`` carrying the nominal placements of ``targets`` (what error models then perturb)."""
    if not targets:
        return geom.copy(targets=np.zeros((0, 4, 4)), target_kinds=(), target_names=())
    return geom.copy(targets=np.array([t.placement for t in targets]), target_kinds=tuple(t.kind for t in targets),
                     target_names=tuple(t.name for t in targets))


def observe(T_M_T: np.ndarray, targets: tuple[Target, ...], placements: np.ndarray | None = None, *,
            sigma_p: float = 0.0, sigma_r: float = 0.0, missing: float = 0.0,
            rng: np.random.Generator | None = None) -> TargetData:
    """Simulated target readings of tool poses ``T_M_T (N, 4, 4)``: Gaussian noise (m, rad) and a
    fraction ``missing`` of unseen readings (every row keeps at least one target), as
    :func:`iwr_calib.measure.observation.observe_targets` (its order of random draws)."""
    rng = rng or np.random.default_rng(0)
    P = np.array([t.placement for t in targets]) if placements is None else np.asarray(placements)
    T = np.asarray(T_M_T, dtype=float)[:, None] @ P.reshape(-1, 4, 4)[None]
    noise = Sigmas(position=sigma_p, rotation=sigma_r) if sigma_p or sigma_r else None
    pos, rot = observe_targets(T, [t.kind for t in targets], noise, missing, rng)
    return TargetData(tuple(targets), pos, rot)
