"""The geometry of a 3-2-1 wire system (:class:`WireSystem`) and its YAML file (SI metres).

See :mod:`iwr_calib.measure.wires` for the measuring principle and the mirror rule."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iwr_calib.errors import ConfigError
from iwr_calib.measure.trilateration import _MAX_LENGTH, DEFAULT_INTERSECTION_TOL  # noqa: F401

__all__ = ["FORMAT", "VERSION", "TrilaterationStep", "WireSystem", "load_wire_system"]

FORMAT = "iwr-calib/wire-system"
VERSION = 1

_MM = 1.0e-3
# Thesis Table 10 with the errata of shared/data/README.md (P_e2 x = -103.92 mm, not -130.92; the
# three effector points 64.511 mm along +z of the tool frame).  Same content as
# robots/config/wires_thesis.yaml (a test checks that they agree).
_THESIS_DEFAULT: dict[str, Any] = {
    "format": FORMAT,
    "version": VERSION,
    "name": "thesis-solidworks-321",
    "base_points": {
        "P_w1": [130.0 * _MM, 0.0, 0.0],
        "P_w2": [65.0 * _MM, 112.58 * _MM, 0.0],
        "P_w3": [-65.0 * _MM, 112.58 * _MM, 0.0],
        "P_w4": [-130.0 * _MM, 0.0, 0.0],
        "P_w5": [-65.0 * _MM, -112.58 * _MM, 0.0],
        "P_w6": [65.0 * _MM, -112.58 * _MM, 0.0],
    },
    "effector_points": {
        "P_e1": [0.0, 120.0 * _MM, 64.511 * _MM],
        "P_e2": [-103.92 * _MM, -60.0 * _MM, 64.511 * _MM],
        "P_e3": [0.0, -120.0 * _MM, 64.511 * _MM],
    },
    "wires": {
        "r1": ["P_w1", "P_e1"],
        "r2": ["P_w2", "P_e1"],
        "r3": ["P_w3", "P_e1"],
        "r4": ["P_w4", "P_e2"],
        "r5": ["P_w5", "P_e2"],
        "r6": ["P_w6", "P_e3"],
    },
    "sequence": [
        {"solve": "P_e1", "centres": ["P_w1", "P_w2", "P_w3"], "side": -1},
        {"solve": "P_e2", "centres": ["P_w4", "P_w5", "P_e1"], "side": -1},
        {"solve": "P_e3", "centres": ["P_w6", "P_e1", "P_e2"], "side": -1},
    ],
    "wire_length_uncertainty": {
        "distribution": "uniform",
        "half_width": 0.005 * _MM,
        "sigma": 0.01 * _MM / np.sqrt(12.0),
    },
    "intersection_tolerance": DEFAULT_INTERSECTION_TOL,
}



# --------------------------------------------------------------------------------------------
# The wire system
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrilaterationStep:
    """One three-sphere intersection of the 3-2-1 solution sequence.

    ``solve`` is the index of the effector point found; ``centres`` are three ``(kind, index)``
    pairs, kind ``"base"`` (a point of {w}, the sphere radius is the wire joining it to the
    solved point) or ``"effector"`` (an already solved point, the radius is the rigid edge
    length in T); ``wires`` holds the wire index used for each centre (-1 for an effector
    centre); ``side`` (+1/-1) is the mirror rule, see the module docstring.
    """

    solve: int
    centres: tuple[tuple[str, int], tuple[str, int], tuple[str, int]]
    wires: tuple[int, int, int]
    side: int


@dataclass(frozen=True, eq=False)
class WireSystem:
    """Geometry of a 3-2-1 wire-based pose measurement system (SI units).

    Attributes
    ----------
    name : str
    base_points : (B, 3) array, m
        Wire exit points ``P_w*`` in the wire frame {w}.
    effector_points : (3, 3) array, m
        Wire attachment points ``P_e*`` in the tool frame T.
    base_names, effector_names, wire_names : tuple of str
    wire_base, wire_effector : tuple of int, length 6
        For wire k, the base point and the effector point it joins.
    steps : tuple of 3 :class:`TrilaterationStep`
        The solution sequence with its mirror rule.
    sigma_r : float, m
        Standard deviation of one wire length (for :func:`pose_covariance`).
    intersection_tol : float, m
        How far the spheres of a trilateration may miss each other (rounding) before the wire
        lengths are rejected as inconsistent.
    """

    name: str
    base_points: np.ndarray
    effector_points: np.ndarray
    base_names: tuple[str, ...]
    effector_names: tuple[str, ...]
    wire_names: tuple[str, ...]
    wire_base: tuple[int, ...]
    wire_effector: tuple[int, ...]
    steps: tuple[TrilaterationStep, ...]
    sigma_r: float
    intersection_tol: float

    @property
    def n_wires(self) -> int:
        return len(self.wire_names)


def _points(raw: Any, key: str, where: str) -> tuple[tuple[str, ...], np.ndarray]:
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f"{where}: '{key}' must be a non-empty mapping name -> [x, y, z] (m)")
    names, pts = [], []
    for name, xyz in raw.items():
        try:
            p = np.asarray(xyz, dtype=float)
        except (TypeError, ValueError):
            p = np.empty(0)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"{where}: {key}.{name} must be three finite numbers (m), got {xyz!r}")
        if np.max(np.abs(p)) > 100.0:
            raise ConfigError(f"{where}: {key}.{name} = {xyz!r} is not in metres")
        names.append(str(name))
        pts.append(p)
    arr = np.array(pts)
    arr.setflags(write=False)
    return tuple(names), arr


def _build(doc: Any, where: str) -> WireSystem:
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level")
    if doc.get("format") != FORMAT:
        raise ConfigError(f"{where}: 'format' must be '{FORMAT}', got {doc.get('format')!r}")
    if doc.get("version") != VERSION:
        raise ConfigError(f"{where}: unsupported version {doc.get('version')!r} (expected {VERSION})")
    missing = [key for key in ("base_points", "effector_points", "wires", "sequence") if key not in doc]
    if missing:
        raise ConfigError(f"{where}: missing key '{missing[0]}'")
    base_names, base = _points(doc["base_points"], "base_points", where)
    eff_names, eff = _points(doc["effector_points"], "effector_points", where)
    if len(eff_names) != 3:
        raise ConfigError(f"{where}: a 3-2-1 system has 3 effector points, got {len(eff_names)}")
    e = eff
    if np.linalg.norm(np.cross(e[1] - e[0], e[2] - e[0])) < 1e-8:
        raise ConfigError(f"{where}: the effector points are collinear")
    bidx = {n: i for i, n in enumerate(base_names)}
    eidx = {n: i for i, n in enumerate(eff_names)}

    wires = doc["wires"]
    if not isinstance(wires, dict) or len(wires) != 6:
        raise ConfigError(f"{where}: 'wires' must map 6 wire names to [base point, effector point]")
    wire_names, wire_base, wire_eff = [], [], []
    for wname, ends in wires.items():
        if (not isinstance(ends, (list, tuple)) or len(ends) != 2 or ends[0] not in bidx
                or ends[1] not in eidx):
            raise ConfigError(f"{where}: wires.{wname} must be [base point, effector point] "
                              f"of the listed points, got {ends!r}")
        wire_names.append(str(wname))
        wire_base.append(bidx[ends[0]])
        wire_eff.append(eidx[ends[1]])

    seq = doc["sequence"]
    if not isinstance(seq, list) or len(seq) != 3:
        raise ConfigError(f"{where}: 'sequence' must list 3 trilateration steps")
    solved: list[int] = []
    used: set[int] = set()
    steps = []
    for k, st in enumerate(seq):
        tag = f"{where}: sequence[{k}]"
        if not isinstance(st, dict) or set(st) != {"solve", "centres", "side"}:
            raise ConfigError(f"{tag} must have exactly the keys solve, centres, side")
        if st["solve"] not in eidx or eidx[st["solve"]] in solved:
            raise ConfigError(f"{tag}: solve must be an effector point not solved yet, got {st['solve']!r}")
        target = eidx[st["solve"]]
        if st["side"] not in (1, -1) or isinstance(st["side"], bool):
            raise ConfigError(f"{tag}: side must be +1 or -1, got {st['side']!r}")
        cs = st["centres"]
        if not isinstance(cs, list) or len(cs) != 3 or len(set(map(str, cs))) != 3:
            raise ConfigError(f"{tag}: centres must be 3 distinct point names")
        centres, cw = [], []
        for c in cs:
            if c in bidx:
                ws_ = [w for w in range(6) if wire_base[w] == bidx[c] and wire_eff[w] == target]
                if len(ws_) != 1:
                    raise ConfigError(f"{tag}: centre {c} is not joined to {st['solve']} by exactly one wire")
                centres.append(("base", bidx[c]))
                cw.append(ws_[0])
                used.add(ws_[0])
            elif c in eidx and eidx[c] in solved:
                centres.append(("effector", eidx[c]))
                cw.append(-1)
            else:
                raise ConfigError(f"{tag}: centre {c!r} is neither a base point nor an effector "
                                  "point solved in an earlier step")
        steps.append(TrilaterationStep(target, tuple(centres), tuple(cw), int(st["side"])))  # type: ignore[arg-type]
        solved.append(target)
    if used != set(range(6)):
        raise ConfigError(f"{where}: the sequence does not use every wire exactly once")

    unc = doc.get("wire_length_uncertainty", {})
    if not isinstance(unc, dict):
        raise ConfigError(f"{where}: 'wire_length_uncertainty' must be a mapping")
    if "sigma" in unc:
        sigma = unc["sigma"]
    elif unc.get("distribution") == "uniform" and "half_width" in unc:
        sigma = 2.0 * float(unc["half_width"]) / np.sqrt(12.0)
    elif not unc:
        sigma = float(_THESIS_DEFAULT["wire_length_uncertainty"]["sigma"])
    else:
        raise ConfigError(f"{where}: wire_length_uncertainty needs 'sigma' or a uniform 'half_width' (m)")
    tol = doc.get("intersection_tolerance", DEFAULT_INTERSECTION_TOL)
    for label, val in (("wire_length_uncertainty.sigma", sigma), ("intersection_tolerance", tol)):
        if (isinstance(val, bool) or not isinstance(val, (int, float))
                or not np.isfinite(val) or not 0.0 <= val < 0.1):
            raise ConfigError(f"{where}: {label} must be a length in metres in [0, 0.1), got {val!r}")
    return WireSystem(
        name=str(doc.get("name", "")),
        base_points=base,
        effector_points=eff,
        base_names=base_names,
        effector_names=eff_names,
        wire_names=tuple(wire_names),
        wire_base=tuple(wire_base),
        wire_effector=tuple(wire_eff),
        steps=tuple(steps),
        sigma_r=float(sigma),
        intersection_tol=float(tol),
    )


def load_wire_system(path: str | Path | None = None) -> WireSystem:
    """Load a wire-system geometry from a YAML file (SI metres).

    ``path=None`` returns the thesis Solidworks setup (Table 10 with the data README's errata),
    identical to ``robots/config/wires_thesis.yaml``.  Malformed files raise
    :class:`~iwr_calib.errors.ConfigError`.
    """
    if path is None:
        return _build(_THESIS_DEFAULT, "<thesis default wire system>")
    import yaml

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read wire-system file ({exc.strerror or exc})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        at = f" (line {line + 1})" if line is not None else ""
        raise ConfigError(f"{p}: not valid YAML{at}") from None
    return _build(doc, str(p))
