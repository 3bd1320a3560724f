"""MJCF (MuJoCo) model of an exported robot: the URDF tree plus the loop closures.

:func:`urdf_to_mjcf` translates a URDF text link by link: every link becomes a ``<body>`` of the
same name (fixed joints weld the body to its parent, so frames such as ``tool``, ``leg2_end``,
``platform_b2`` or ``target1`` remain bodies), every moving joint a ``<joint>`` of the same name
(revolute -> hinge, prismatic -> slide, with its range), every ``<inertial>`` an ``<inertial>``
and every visual / collision primitive a ``<geom>``.  Each loop closure of the loops file
becomes an ``<equality><connect site1 site2>``: a site at the origin of each loop frame, and the
constraint holds when the two sites coincide (site semantics: no dependence on ``qpos0``).

Conventions of the generated file: SI units, angles in radians, quaternions ``w x y z``;
the URDF root link is a body at the origin of ``worldbody`` (named ``M`` when the link is
``world``: the measurement frame of exported robots), so the whole robot can be moved or attached
as one body.  Visual geoms
are in group 2 and never collide; collision geoms are in group 3 with ``contype=1 conaffinity=0``:
they touch environment geoms whose ``conaffinity`` has bit 1 set but never each other (the
primitives overlap at every joint).  ``keyframes`` become ``<keyframe><key>`` entries (e.g. the
closed home configuration).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping

import numpy as np
import pinocchio as pin


SOLREF = "0.002 1"  # stiff loop constraints: time constant 2 ms = 2 time steps
SOLIMP = "0.9999 0.9999 0.001"


def site_name(frame: str) -> str:
    """Name of the MJCF site at the origin of a loop frame (sites and bodies need distinct names
    for Pinocchio's MJCF reader, which makes a frame of each)."""
    return f"{frame}_site"


def root_body(root_link: str) -> str:
    """Name of the MJCF body of the URDF root link (``world`` is MuJoCo's worldbody: ``M`` instead,
    the measurement frame of exported robots)."""
    return "M" if root_link == "world" else root_link


def _attr(elem: ET.Element, key: str) -> str:
    """The required attribute ``key`` of ``elem`` (``ValueError`` naming it when absent)."""
    value = elem.get(key)
    if value is None:
        raise ValueError(f"URDF <{elem.tag}> has no {key!r} attribute")
    return value


def _child(elem: ET.Element, tag: str) -> ET.Element:
    """The required child ``<tag>`` of ``elem`` (``ValueError`` naming it when absent)."""
    sub = elem.find(tag)
    if sub is None:
        raise ValueError(f"URDF <{elem.tag}> has no <{tag}>")
    return sub


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if text is None or not text.strip():
        return np.full(n, default)
    values = np.array([float(x) for x in text.split()])
    if values.shape != (n,):
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return values


def _fmt(values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _origin(elem: ET.Element | None) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), quaternion w x y z (4,)) of a URDF ``<origin>`` (absent: identity)."""
    if elem is None:
        return np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    xyz = _floats(elem.get("xyz"), 3)
    rpy = _floats(elem.get("rpy"), 3)
    q = pin.Quaternion(pin.rpy.rpyToMatrix(*rpy))
    q.normalize()
    return xyz, np.array([q.w, q.x, q.y, q.z])


def _place(elem: ET.Element, origin: ET.Element | None) -> None:
    pos, quat = _origin(origin)
    elem.set("pos", _fmt(pos))
    elem.set("quat", _fmt(quat))


def _geom(parent: ET.Element, src: ET.Element, kind: str, colors: Mapping[str, str], name: str) -> None:
    """A ``<geom>`` from a URDF ``<visual>`` or ``<collision>`` primitive (meshes are skipped)."""
    shape = src.find("geometry")
    if shape is None or len(shape) == 0:
        return
    g = shape[0]
    geom = ET.SubElement(parent, "geom", name=name)
    if g.tag == "cylinder":
        geom.set("type", "cylinder")
        geom.set("size", _fmt([float(_attr(g, "radius")), 0.5 * float(_attr(g, "length"))]))
    elif g.tag == "sphere":
        geom.set("type", "sphere")
        geom.set("size", _fmt([float(_attr(g, "radius"))]))
    elif g.tag == "box":
        geom.set("type", "box")
        geom.set("size", _fmt(0.5 * _floats(g.get("size"), 3)))
    else:
        parent.remove(geom)
        return
    _place(geom, src.find("origin"))
    if kind == "visual":
        geom.set("group", "2")
        geom.set("contype", "0")
        geom.set("conaffinity", "0")
        mat = src.find("material")
        if mat is not None:
            color = mat.find("color")
            rgba = color.get("rgba") if color is not None else colors.get(mat.get("name", ""))
            if rgba:
                geom.set("rgba", rgba)
    else:
        geom.set("group", "3")
        geom.set("contype", "1")
        geom.set("conaffinity", "0")
        geom.set("rgba", "0.5 0.5 0.5 0.3")
    geom.set("mass", "0")


def _inertial(body: ET.Element, link: ET.Element) -> None:
    src = link.find("inertial")
    if src is None:
        return
    mass = float(_attr(_child(src, "mass"), "value"))
    inertia = _child(src, "inertia")
    v = {k: float(inertia.get(k, 0.0)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
    origin = src.find("origin")
    rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
    R = pin.rpy.rpyToMatrix(*rpy)
    Ib = R @ np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                       [v["ixz"], v["iyz"], v["izz"]]]) @ R.T  # inertia about the COM, in the body frame
    pos = _floats(origin.get("xyz") if origin is not None else None, 3)
    ET.SubElement(body, "inertial", mass=repr(mass), pos=_fmt(pos),
                  fullinertia=_fmt([Ib[0, 0], Ib[1, 1], Ib[2, 2], Ib[0, 1], Ib[0, 2], Ib[1, 2]]))


def urdf_to_mjcf(urdf: str, loops: list[dict], *, keyframes: Mapping[str, Mapping[str, float]] | None = None,
                 comment: str = "") -> str:
    """MJCF text of a URDF tree with the loop closures ``loops`` (``{name, frame1, frame2}``, 3-D).

    The loop frames must be links of the URDF.  ``keyframes`` maps a key name to joint values by
    joint name (m, rad; joints not given take 0).  Raises ``ValueError`` for a URDF that is not a
    tree or a loop frame that is not a link.
    """
    root = ET.fromstring(urdf)
    links = {_attr(link, "name"): link for link in root.findall("link")}
    joints = root.findall("joint")
    children: dict[str, list[ET.Element]] = {}
    child_links = set()
    for j in joints:
        parent, child = _attr(_child(j, "parent"), "link"), _attr(_child(j, "child"), "link")
        if child in child_links:
            raise ValueError(f"URDF link {child!r} has two parents (not a tree)")
        child_links.add(child)
        children.setdefault(parent, []).append(j)
    roots = [name for name in links if name not in child_links]
    if len(roots) != 1:
        raise ValueError(f"URDF has {len(roots)} root links {roots}, expected one")
    colors: dict[str, str] = {}
    for mat in root.findall("material"):
        color = mat.find("color")
        rgba, name = (color.get("rgba") if color is not None else None), mat.get("name")
        if rgba and name is not None:   # (a nameless material is never looked up)
            colors[name] = rgba
    sites = {name for loop in loops for name in (loop["frame1"], loop["frame2"])}
    missing = sorted(sites - set(links))
    if missing:
        raise ValueError(f"loop frames {missing} are not links of the URDF")

    mj = ET.Element("mujoco", model=root.get("name", "robot"))
    ET.SubElement(mj, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    ET.SubElement(mj, "option", timestep="0.001", integrator="implicitfast")
    world = ET.SubElement(mj, "worldbody")
    order: list[str] = []  # moving joints in MJCF (qpos) order

    def fill(body: ET.Element, link_name: str, anchor: ET.Element, T_anchor: np.ndarray) -> None:
        """Write link ``link_name`` into ``body``; ``anchor`` is the nearest body with a joint (or
        the world) and ``T_anchor`` the pose of ``body`` in it."""
        link = links[link_name]
        _inertial(body, link)
        for k, v in enumerate(link.findall("visual")):
            _geom(body, v, "visual", colors, f"{link_name}_visual{k}")
        for k, c in enumerate(link.findall("collision")):
            _geom(body, c, "collision", colors, f"{link_name}_collision{k}")
        if link_name in sites:
            # in the moving body itself: Pinocchio's MJCF reader drops the placements of welded bodies
            q = pin.Quaternion(T_anchor[:3, :3])
            q.normalize()
            ET.SubElement(anchor, "site", name=site_name(link_name), pos=_fmt(T_anchor[:3, 3]),
                          quat=_fmt([q.w, q.x, q.y, q.z]), size="0.005")
        for j in children.get(link_name, []):
            child = _attr(_child(j, "child"), "link")
            sub = ET.SubElement(body, "body", name=child)
            _place(sub, j.find("origin"))
            kind = j.get("type")
            if kind in ("revolute", "continuous", "prismatic"):
                axis_elem = j.find("axis")
                axis = _floats(axis_elem.get("xyz") if axis_elem is not None else None, 3, 0.0)
                if not np.any(axis):
                    axis = np.array([1.0, 0.0, 0.0])
                jt = ET.SubElement(sub, "joint", name=_attr(j, "name"),
                                   type="slide" if kind == "prismatic" else "hinge", axis=_fmt(axis))
                limit = j.find("limit")
                if kind != "continuous" and limit is not None and limit.get("lower") is not None:
                    jt.set("range", _fmt([float(_attr(limit, "lower")), float(_attr(limit, "upper"))]))
                order.append(_attr(j, "name"))
            elif kind != "fixed":
                raise ValueError(f"URDF joint {j.get('name')!r} of type {kind!r} is not supported")
            if kind == "fixed":
                pos, quat = _origin(j.find("origin"))
                T = np.eye(4)
                T[:3, :3] = pin.Quaternion(*quat).matrix()  # (w, x, y, z)
                T[:3, 3] = pos
                fill(sub, child, anchor, T_anchor @ T)
            else:
                fill(sub, child, sub, np.eye(4))

    # one root body at the identity carries the robot (Pinocchio's MJCF reader drops the pose of
    # bodies placed directly in the worldbody, such as S of a calibrated robot)
    top = ET.SubElement(world, "body", name=root_body(roots[0]), pos="0 0 0", quat="1 0 0 0")
    if links[roots[0]].find("inertial") is None:  # Pinocchio's reader needs an inertia on every body
        ET.SubElement(top, "inertial", mass="0.001", pos="0 0 0", diaginertia="1e-07 1e-07 1e-07")
    fill(top, roots[0], top, np.eye(4))
    if comment:
        mj.insert(0, ET.Comment(f" {comment} "))
    eq = ET.SubElement(mj, "equality")
    for loop in loops:
        ET.SubElement(eq, "connect", name=str(loop.get("name", loop["frame1"])), site1=site_name(loop["frame1"]),
                      site2=site_name(loop["frame2"]), solref=SOLREF, solimp=SOLIMP)
    if keyframes:
        kf = ET.SubElement(mj, "keyframe")
        for key, values in keyframes.items():
            unknown = sorted(set(values) - set(order))
            if unknown:
                raise ValueError(f"keyframe {key!r}: no moving joints {unknown}")
            ET.SubElement(kf, "key", name=key, qpos=_fmt([values.get(n, 0.0) for n in order]))
    ET.indent(mj, space="  ")
    return ET.tostring(mj, encoding="unicode") + "\n"


def mjcf_joint_order(mjcf: str) -> list[str]:
    """Names of the moving joints of an MJCF text in document (``qpos``) order."""
    return [_attr(j, "name") for j in ET.fromstring(mjcf).iter("joint")]


__all__ = ["urdf_to_mjcf", "mjcf_joint_order", "site_name", "root_body"]
