"""One copy of each object and a table of poses: how the pose-by-pose view stays small.

A pose-by-pose view is drawn as one subtree per pose and layer (``/meshcat/calibrated/pose_07``,
``/meshcat/measured/pose_07``...).  Sent as such, a 60-pose IWR view repeated the robot's
objects 120 times (6.4 MB, 7,638 meshcat commands; minutes to a first frame in a headless browser).
:func:`compact_layers` folds the subtrees of a layer into ONE (``/meshcat/calibrated/...``: every
object sent once) when they hold the same objects (same geometry, material and properties; uuids
aside) and differ only in their transforms and in which nodes are present.  What differs goes into
a :class:`PoseTable`: per node, its transform in each pose (position, quaternion, scale, float32)
and, when some pose lacks it, its visibility.  The page's script
(:data:`iwr_calib.present.animation`'s) applies pose ``k`` of the table: the view shows one pose at
a time, and for ``#all`` clones each node once per pose.

A layer whose subtrees differ otherwise (e.g. a skeleton link whose length changes with a
prismatic joint) is kept as it was, one subtree per pose, and the table only switches their
visibility.  Transforms that are the same in every pose stay ordinary meshcat transforms.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from iwr_calib.present.scene_html import rename_uuids, uuid_names


@dataclass
class Channel:
    """One scene node driven by the pose table.

    ``path``: its meshcat path below ``/meshcat`` (``"calibrated/visuals/platform_0"``);
    ``T`` (N, 4, 4): its transform in each pose (None: not moved); ``visible`` (N,) bool (None: in
    every pose); ``own_pose``: a node drawn for one pose only (a layer that could not be folded):
    ``#all`` shows it as is instead of cloning it; ``attach``: the path of another channel's node
    whose transform differs from this one's by the same transform in every pose (another visual of
    the same body): the page makes this node its child, so that it moves with it (no data of its own).
    """

    path: str
    T: np.ndarray | None = None
    visible: np.ndarray | None = None
    own_pose: bool = False
    attach: str | None = None      # moves with this channel's node (a constant relative transform)


@dataclass
class PoseTable:
    """The per-pose state of a folded pose-by-pose scene (see the module docstring)."""

    n: int
    channels: list[Channel] = field(default_factory=list)
    folded: list[str] = field(default_factory=list)      # layers folded into one subtree
    kept: list[str] = field(default_factory=list)        # layers kept as one subtree per pose

    def channel(self, path: str) -> Channel:
        for c in self.channels:
            if c.path == path:
                return c
        raise KeyError(path)

    def to_json(self) -> str:
        """The table for the page: per channel its path and only what changes between poses
        (``p`` positions, ``q`` quaternions xyzw, ``s`` scales: base64 little-endian float32;
        ``v``: a string of ``0``/``1`` per pose; ``own``: a pose's own copy)."""
        out = []
        index = {c.path: i for i, c in enumerate(self.channels)}
        for c in self.channels:
            d: dict = {"path": ["meshcat", *c.path.split("/")]}
            if c.attach is not None:
                d["attach"] = index[c.attach]
            if c.T is not None:
                p, q, s = decompose(c.T)
                for key, a in (("p", p), ("q", q), ("s", s)):
                    if not np.allclose(a, a[:1], rtol=0, atol=0 if key != "s" else 1e-12):
                        d[key] = _f32(a)          # a scale of 1 +- 2e-16 (rounding) is no scale
            if c.visible is not None:
                d["v"] = "".join("1" if v else "0" for v in c.visible)
            if c.own_pose:
                d["own"] = 1
            out.append(d)
        return json.dumps({"n": self.n, "nodes": out}, separators=(",", ":"))


def _f32(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def decompose(T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions (N, 3), unit quaternions xyzw (N, 4) and positive scales (N, 3) of transforms
    ``T (N, 4, 4) = [R diag(s) | p]`` (what three.js's ``Matrix4.decompose`` gives)."""
    from iwr_calib.model import se3

    T = np.asarray(T, dtype=float)
    s = np.linalg.norm(T[:, :3, :3], axis=1)
    R = T[:, :3, :3] / np.where(s > 0, s, 1.0)[:, None, :]
    return T[:, :3, 3].copy(), se3.matrix_to_quat(R), s


# ----------------------------------------------------------------------------- the recorder's tree
def _unpack(packed: bytes) -> dict:
    import umsgpack

    return umsgpack.unpackb(packed)


def _canonical(packed: bytes):
    """A command without its path and with its uuids renamed in order of appearance (``u0``, ``u1``...)."""
    d = _unpack(packed)
    d.pop("path", None)
    return rename_uuids(d, uuid_names(d))


#: relative difference below which two numbers of an object count as the same (a skeleton's link
#: length computed in each pose differs in its last bits)
SAME_NUMBER = 1e-9


def _same_object(a, b) -> bool:
    """Equal canonical commands, numbers within :data:`SAME_NUMBER` (relative)."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_object(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_object(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= SAME_NUMBER * max(abs(a), abs(b))
    return type(a) is type(b) and a == b


def _repath(packed: bytes, path: str) -> bytes:
    import umsgpack

    d = _unpack(packed)
    d["path"] = path
    return umsgpack.packb(d)


def _matrix(packed: bytes | None) -> np.ndarray:
    if packed is None:
        return np.eye(4)
    return np.array(_unpack(packed)["matrix"], dtype=float).reshape(4, 4).T


def _child(node, name: str):
    return node.get(name) if node is not None else None


def _find(tree, path: Sequence[str]):
    node = tree
    for p in path:
        node = _child(node, p)
        if node is None:
            return None
    return node


def _flatten(node, prefix: tuple = ()) -> dict[tuple, Any]:
    """``{relative path: node}`` of a subtree, its root ``()`` first, parents before children."""
    out: dict[tuple, Any] = {prefix: node}
    for key, child in node.items():
        out.update(_flatten(child, prefix + (key,)))
    return out


# ----------------------------------------------------------------------------- folding
def compact_layers(recorder, labels: Sequence[str], groups: Sequence[Sequence[str]]) -> PoseTable:
    """Fold the per-pose subtrees of ``recorder`` (a :class:`~iwr_calib.present.scene_html.SceneRecorder`).

    ``labels[k]``: the scene-tree name of pose ``k`` (``pose_07``); ``groups[k]``: the paths below
    ``/meshcat`` shown with pose ``k`` (``"calibrated/pose_07"``, ``"measured/pose_07"``...), each
    ``<layer>/<label>``.  Returns the :class:`PoseTable` that shows pose ``k`` of the folded scene.
    """
    n = len(labels)
    table = PoseTable(n)
    layers: dict[str, list[bool]] = {}
    for k, (lab, paths) in enumerate(zip(labels, groups)):
        for p in paths:
            layer, _, last = p.rpartition("/")
            if last != lab or not layer:
                raise ValueError(f"path {p!r} of pose {lab!r} is not <layer>/{lab}")
            layers.setdefault(layer, [False] * n)[k] = True
    root = recorder.tree["meshcat"]
    for layer, present in layers.items():
        if not _fold(root, layer, list(labels), present, table):
            _keep(root, layer, list(labels), present, table)
    return table


def _keep(root, layer: str, labels: list[str], present: list[bool], table: PoseTable) -> None:
    """A layer that cannot be folded: its per-pose subtrees stay, each visible in its own pose."""
    table.kept.append(layer)
    for k, lab in enumerate(labels):
        if present[k] and _find(root, [*layer.split("/"), lab]) is not None:
            vis = np.zeros(len(labels), bool)
            vis[k] = True
            table.channels.append(Channel(f"{layer}/{lab}", visible=vis, own_pose=True))


def _fold(root, layer: str, labels: list[str], present: list[bool], table: PoseTable) -> bool:
    """Fold ``layer``'s subtrees into one (see the module docstring); False (nothing changed) when
    they hold different objects, or the layer has other children than its poses' subtrees."""
    n = len(labels)
    base = _find(root, layer.split("/"))
    if base is None:
        return False
    if set(base.keys()) - set(labels):
        return False
    subtrees = [_child(base, lab) if present[k] else None for k, lab in enumerate(labels)]
    flat = [None if s is None else _flatten(s) for s in subtrees]
    paths: list[tuple] = []
    for f in flat:
        for p in f or ():
            if p not in paths:
                paths.append(p)
    if len(paths) < 1 or base.object is not None or base.transform is not None or base.properties:
        return False
    sig: dict[tuple, list] = {}
    for f in flat:
        for p, node in (f or {}).items():
            s = [None if node.object is None else _canonical(node.object), [_canonical(x) for x in node.properties]]
            if not _same_object(sig.setdefault(p, s), s):
                return False
    # transforms and presence per node
    T = {p: np.repeat(np.eye(4)[None], n, axis=0) for p in paths}
    here = {p: np.zeros(n, bool) for p in paths}
    for k, f in enumerate(flat):
        for p, node in (f or {}).items():
            here[p][k] = True
            T[p][k] = _matrix(node.transform)
    first = {p: int(np.argmax(here[p])) for p in paths}
    for p in paths:                               # a missing pose takes a present one's transform
        T[p][~here[p]] = T[p][first[p]]
    moving = {p for p in paths if not np.all(T[p] == T[p][:1])}
    shown = {}
    for p in paths:
        parent_here = here[p[:-1]] if p else np.ones(n, bool)
        shown[p] = None if np.array_equal(here[p], parent_here) else here[p]
    channel_paths = [p for p in paths if p in moving or shown[p] is not None]
    for p in channel_paths:
        if any(p[:i] in channel_paths for i in range(len(p))):
            return False                           # nested moving nodes: #all could not clone them
    # rebuild: one subtree at <layer>/..., the first pose's objects, pose 0's transforms
    for lab in labels:
        base.pop(lab, None)
    for p in paths:                                # () is the layer's node itself
        src = next(f[p] for f in flat if f and p in f)
        dst = base
        for key in p:
            dst = dst[key]
        full = "/" + "/".join(["meshcat", *layer.split("/"), *p])
        dst.object = None if src.object is None else _repath(src.object, full)
        dst.properties = [_repath(x, full) for x in src.properties]
        dst.transform = None if (src.transform is None and p not in moving) else _transform(T[p][0], full)
    table.folded.append(layer)
    attach = _bodies([p for p in channel_paths if p in moving], T, here, shown)
    for p in channel_paths:
        name = "/".join([layer, *p])
        if p in attach:
            table.channels.append(Channel(name, attach="/".join([layer, *attach[p]])))
        else:
            table.channels.append(Channel(name, T=T[p] if p in moving else None, visible=shown[p]))
    return True


#: largest difference (m, or 1 for rotation entries) of two nodes' relative transforms over the
#: poses for them to count as one rigid body
RIGID_TOLERANCE = 1e-9


def _bodies(paths: list[tuple], T: dict, here: dict, shown: dict) -> dict[tuple, tuple]:
    """``{node: node it is rigidly attached to}``: nodes without scale, present and shown in the same
    poses, whose relative transform is the same in every pose (visuals of one body, a tool frame)."""
    from iwr_calib.model import se3

    def unscaled(A):
        return np.allclose(np.linalg.norm(A[:, :3, :3], axis=1), 1.0, rtol=0, atol=1e-12)

    roots: list[tuple] = []
    out: dict[tuple, tuple] = {}
    for b in paths:
        if unscaled(T[b]):
            for a in roots:
                if not (np.array_equal(here[a], here[b]) and _same(shown[a], shown[b])):
                    continue
                C = se3.inv(T[a][:1]) @ T[b][:1]
                if np.max(np.abs(T[a] @ C - T[b])) < RIGID_TOLERANCE:
                    out[b] = a
                    break
            else:
                roots.append(b)
    return out


def _same(a, b) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def _transform(T: np.ndarray, path: str) -> bytes:
    import umsgpack

    return umsgpack.packb({"type": "set_transform", "path": path, "matrix": [float(x) for x in T.T.ravel()]})


__all__ = ["Channel", "PoseTable", "compact_layers", "decompose"]
