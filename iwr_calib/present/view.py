"""Robot scenes for meshcat, written as standalone HTML files that open offline.

A :class:`RobotScene` wraps a :class:`meshcat.Visualizer` whose window is a
:class:`SceneRecorder` instead of meshcat's ZeroMQ server: every ``set_object`` /
``set_transform`` / ``set_property`` / ``delete`` is kept in a scene tree (the same bookkeeping the
meshcat server does), and :meth:`RobotScene.static_html` packs the final tree, with meshcat's own
JavaScript viewer (``meshcat/viewer/dist/main.min.js``, three.js included) inlined, into one HTML
file.  No server or network is needed to build or open it.

Robots are turned into meshcat objects by Pinocchio's
:class:`pinocchio.visualize.MeshcatVisualizer` (cylinder/box/sphere primitives and meshes of the
URDF visuals), one per configuration, each under its own namespace.

Scene layout (meshcat paths; ``<label>`` is one configuration)::

    /meshcat/frames/M                      measurement frame M (triad at the origin)
    /meshcat/frames/S                      robot base frame S (triad at T_M_S)
    /meshcat/<name>/<label>/visuals/<geom> a robot (solid), <name> default "robot"
    /meshcat/<name>/<label>/tool           its tool frame T (triad)
    /meshcat/<ghost>/<label>/visuals/...   a translucent ghost (e.g. "nominal", opacity 0.3)
    /meshcat/measured/<label>              a measured tool position (sphere) [and pose (triad)]
    /meshcat/errors_x100                   error vectors predicted -> measured, scaled x100

Triads are red/green/blue for x/y/z.  A legend in the page names every layer and the error
scale; the layers can be toggled in meshcat's "Open Controls" panel.

>>> from iwr_calib.model.robot import load_robot
>>> robot = load_robot("iwr")
>>> write_robot_html(robot, [robot.home_readings()], "robot.html")   # doctest: +SKIP
"""

from __future__ import annotations

import base64
import html as _html
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from iwr_calib.errors import DataError, OutputError

_VIEWER_JS = None  # cached text of meshcat's main.min.js

#: colours (0xRRGGBB) used by the scene
AXIS_COLORS = (0xE02020, 0x20B020, 0x2040E0)
GHOST_COLOR = (0.55, 0.75, 1.0)
GHOST_OPACITY = 0.3
MEASURED_COLOR = 0xD020D0
ERROR_COLOR = 0xFF3000
DEFAULT_ERROR_SCALE = 100.0


def _import_meshcat():
    """``import meshcat``, without the DeprecationWarning its server module's pyzmq import gives."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated", category=DeprecationWarning)
        import meshcat
        import meshcat.geometry  # noqa: F401
        import meshcat.servers.tree  # noqa: F401
        import meshcat.servers.zmqserver  # noqa: F401
    return meshcat


# ----------------------------------------------------------------------------- recorder window
class SceneRecorder:
    """A meshcat "window" that records commands instead of sending them to a server.

    It keeps the scene tree exactly as ``meshcat.servers.zmqserver`` does (the last object,
    transform and properties of each path), so :meth:`get_scene` (what
    :meth:`meshcat.Visualizer.static_html` calls) returns the final scene.
    """

    def __init__(self, title: str = "iwr-calib", legend: Sequence[tuple[str, str]] = ()) -> None:
        _import_meshcat()
        from meshcat.servers.tree import SceneTree

        self._SceneTree = SceneTree
        self.tree = SceneTree()
        self.n_commands = 0
        self.title = title
        self.legend: list[tuple[str, str]] = list(legend)
        self.extra_js = ""

    # meshcat.Visualizer's window interface ---------------------------------------------------
    def send(self, command) -> None:
        import umsgpack
        from meshcat.servers.tree import find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        packed = umsgpack.packb(data)
        self.n_commands += 1
        if kind == "set_object":
            node = find_node(self.tree, path)
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            find_node(self.tree, path).transform = packed
        elif kind == "set_property":
            find_node(self.tree, path).properties.append(packed)
        elif kind == "set_animation":
            find_node(self.tree, path).animation = packed
        elif kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = self._SceneTree()
        else:
            raise ValueError(f"an offline meshcat scene cannot handle {kind!r} commands")

    def get_scene(self) -> str:
        return scene_html(self.commands(), title=self.title, legend=self.legend, extra_js=self.extra_js)

    def open(self):
        raise RuntimeError("an offline meshcat scene has no server to open: write it with save_html()")

    def wait(self):
        raise RuntimeError("an offline meshcat scene has no browser connection to wait for")

    def get_image(self):
        raise RuntimeError("an offline meshcat scene cannot capture images; open its HTML in a browser")

    def close(self) -> None:
        pass

    # inspection -----------------------------------------------------------------------------
    def commands(self) -> list[bytes]:
        """The msgpack-encoded commands that rebuild the scene, parents before children."""
        from meshcat.servers.tree import walk

        out = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def object_paths(self) -> list[str]:
        """Paths (``/meshcat/...``) of all nodes that carry an object."""
        out = []

        def rec(node, prefix):
            for key, child in node.items():
                p = f"{prefix}/{key}"
                if child.object is not None:
                    out.append(p)
                rec(child, p)

        rec(self.tree, "")
        return out


def viewer_js() -> str:
    """The text of meshcat's bundled viewer (three.js + MeshCat), to inline in a page."""
    global _VIEWER_JS
    if _VIEWER_JS is None:
        _import_meshcat()
        from meshcat.servers.zmqserver import VIEWER_ROOT

        _VIEWER_JS = (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")
        if "</script" in _VIEWER_JS.lower():  # would end the inline <script> early
            _VIEWER_JS = re.sub(r"</(script)", r"<\\/\1", _VIEWER_JS, flags=re.IGNORECASE)
    return _VIEWER_JS


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #iwr-legend {{ position: absolute; left: 8px; top: 8px; padding: 6px 10px; max-width: 45vw;
    background: rgba(255, 255, 255, 0.85); border-radius: 4px; color: #111;
    font: 13px/1.35 sans-serif; pointer-events: none; }}
  #iwr-legend b {{ font-size: 14px; }}
  #iwr-error {{ margin-top: 4px; color: #b00000; font-weight: bold; }}
  #iwr-legend .sw {{ display: inline-block; width: 11px; height: 11px; margin-right: 6px;
    vertical-align: -1px; border: 1px solid #444; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="iwr-legend"><b>{title}</b>{legend}</div>
<script>
{viewer_js}
</script>
<script>
var viewer = null;
try {{
  viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
}} catch (e) {{
  var msg = document.createElement("div");
  msg.id = "iwr-error";
  msg.textContent = "This browser cannot draw the 3-D scene (WebGL unavailable?): " + e;
  document.getElementById("iwr-legend").appendChild(msg);
}}
if (viewer) (function () {{
  var commands = [
{commands}
  ];
  for (var i = 0; i < commands.length; i++) {{
    var s = atob(commands[i]), b = new Uint8Array(s.length);
    for (var k = 0; k < s.length; k++) b[k] = s.charCodeAt(k);
    viewer.handle_command_bytearray(b);
  }}
{extra_js}
}})();
</script>
<script id="embedded-json"></script>
</body>
</html>
"""


def scene_html(commands: Iterable[bytes], *, title: str = "iwr-calib", legend: Sequence[tuple[str, str]] = (),
               extra_js: str = "") -> str:
    """A standalone HTML page that replays msgpack-encoded meshcat ``commands`` offline.

    ``legend`` rows are ``(css colour, text)``; an empty colour gives a plain line.
    """
    rows = []
    for color, text in legend:
        swatch = f'<span class="sw" style="background:{_html.escape(color)}"></span>' if color else ""
        rows.append(f"<br>{swatch}{_html.escape(text)}")
    cmds = ",\n".join(f'    "{base64.b64encode(c).decode("ascii")}"' for c in commands)
    return _PAGE.format(title=_html.escape(title), legend="".join(rows), viewer_js=viewer_js(), commands=cmds,
                        extra_js=extra_js)


# ----------------------------------------------------------------------------- geometry helpers
# meshcat's scene is z-up (the three.js scene is turned -90 deg about x) and its camera sits in a
# node turned back +90 deg: camera position and orbit target are in three.js (y-up) world
# coordinates, (x, y, z) of M -> (x, z, -y).
_CAMERA_JS = """  (function (p, t) {{
    var cam = viewer.camera, ctl = viewer.controls;
    if (!cam || !ctl || !ctl.target) return;
    cam.position.set(p[0], p[2], -p[1]);
    ctl.target.set(t[0], t[2], -t[1]);
    ctl.update();
    viewer.set_dirty();
  }})({p}, {t});"""


def _css(color: int | Sequence[float]) -> str:
    if isinstance(color, (int, np.integer)):
        return f"#{int(color):06x}"
    r, g, b = (int(round(255 * float(c))) for c in color[:3])
    return f"#{r:02x}{g:02x}{b:02x}"


def _hex(color: int | Sequence[float]) -> int:
    if isinstance(color, (int, np.integer)):
        return int(color)
    r, g, b = (int(round(255 * float(c))) for c in color[:3])
    return (r << 16) | (g << 8) | b


def _axis_cylinder_pose(axis: int, length: float) -> np.ndarray:
    """Pose of a meshcat cylinder (along its local y) lying on ``axis`` from 0 to ``length``."""
    T = np.eye(4)
    if axis == 0:  # y -> x
        T[:3, :3] = [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]
    elif axis == 2:  # y -> z
        T[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    T[axis, 3] = length / 2
    return T


def _segment_pose(p0: np.ndarray, p1: np.ndarray) -> tuple[np.ndarray, float]:
    """Pose of a cylinder (local y axis) from ``p0`` to ``p1`` and its length."""
    d = np.asarray(p1, float) - np.asarray(p0, float)
    n = float(np.linalg.norm(d))
    T = np.eye(4)
    T[:3, 3] = (np.asarray(p0, float) + np.asarray(p1, float)) / 2
    if n > 0:
        y = d / n
        a = np.array([1.0, 0, 0]) if abs(y[0]) < 0.9 else np.array([0, 0, 1.0])
        x = np.cross(y, a)
        x /= np.linalg.norm(x)
        z = np.cross(x, y)
        T[:3, :3] = np.column_stack([x, y, z])
    return T, n


def _safe_name(label: str) -> str:
    name = re.sub(r"[^A-Za-z0-9_.+-]+", "_", str(label)).strip("_")
    return name or "_"


def _positions(X, what: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Positions (N,3) and, for poses, rotations (N,3,3) from (N,3), (3,), (N,4,4) or (4,4)."""
    X = np.asarray(X, dtype=float)
    if X.shape[-2:] == (4, 4):
        X = X.reshape(-1, 4, 4)
        return X[:, :3, 3], X[:, :3, :3]
    if X.shape[-1:] == (3,) and X.ndim <= 2:
        return X.reshape(-1, 3), None
    raise DataError(f"{what}: expected positions (N, 3) or poses (N, 4, 4), got an array of shape {X.shape}")


def _readings_rows(readings_list) -> np.ndarray:
    R = np.asarray(readings_list, dtype=float)
    if R.ndim == 1:
        R = R[None, :]
    if R.ndim != 2 or R.shape[1] != 10 or len(R) == 0:
        raise DataError(f"robot configurations need rows of 10 readings [q1..q4, l1..l6], got shape {R.shape}")
    return R


_TEMPLATE_MODELS: dict[str, object] = {}


def _template_model(robot):
    """The unmodified model of the robot's URDF (where its visual placements were measured)."""
    import pinocchio as pin

    m = _TEMPLATE_MODELS.get(robot.urdf)
    if m is None:
        m = pin.buildModelFromXML(robot.urdf)
        if len(_TEMPLATE_MODELS) > 8:
            _TEMPLATE_MODELS.clear()
        _TEMPLATE_MODELS[robot.urdf] = m
    return m


def _visual_model(robot, color=None, opacity: float | None = None):
    """A copy of the robot's visual model, re-anchored on the robot's (perturbed) frames, recoloured.

    ``Robot.with_geometry`` moves joints and frames but keeps the URDF visual model, whose
    placements are relative to the parent *joints* of the URDF: each visual is moved with its
    parent frame so that, e.g., the base sphere follows a changed base pose.
    """
    vm = robot.visual_model.copy()
    tmpl = _template_model(robot)
    model = robot.model
    for go in vm.geometryObjects:
        f = go.parentFrame
        if 0 <= f < min(tmpl.nframes, model.nframes) and tmpl.frames[f].name == model.frames[f].name:
            old, new = tmpl.frames[f].placement, model.frames[f].placement
            if not old.isApprox(new):
                go.placement = new * old.inverse() * go.placement
        rgba = np.array(go.meshColor, dtype=float)
        if color is not None:
            rgba[:3] = color[:3]
        if opacity is not None:
            rgba[3] = opacity
        go.meshColor = rgba
    return vm


# ----------------------------------------------------------------------------- the scene
@dataclass
class _Bounds:
    lo: np.ndarray
    hi: np.ndarray

    def add(self, P) -> None:
        P = np.asarray(P, float).reshape(-1, 3)
        P = P[np.all(np.isfinite(P), axis=1)]
        if len(P):
            self.lo = np.minimum(self.lo, P.min(0))
            self.hi = np.maximum(self.hi, P.max(0))


class RobotScene:
    """A meshcat scene of IWR robots, measured poses and errors, saved as offline HTML.

    ``scene.vis`` is the underlying :class:`meshcat.Visualizer` (at ``/meshcat``): anything
    meshcat can draw can be added to it.  Nothing is sent anywhere until :meth:`save_html`.
    """

    def __init__(self, title: str = "iwr-calib", *, grid: bool = True) -> None:
        meshcat = _import_meshcat()

        self.title = title
        self.recorder = SceneRecorder(title)
        self.vis = meshcat.Visualizer(window=self.recorder)
        self.legend = self.recorder.legend
        self._bounds = _Bounds(np.full(3, np.inf), np.full(3, -np.inf))
        self._bounds.add(np.zeros(3))
        self._camera: tuple = (None, None)
        self._names: set[str] = set()
        self.vis["/Axes"].set_property("visible", False)  # replaced by the labelled frame M
        if not grid:
            self.vis["/Grid"].set_property("visible", False)
        self.vis["/Background"].set_property("top_color", [0.97, 0.97, 0.98])
        self.vis["/Background"].set_property("bottom_color", [0.72, 0.75, 0.80])

    # -------------------------------------------------------------------------- building blocks
    def add_legend(self, text: str, color: int | Sequence[float] | None = None) -> None:
        """One line of the legend (with a colour swatch when ``color`` is given)."""
        self.legend.append((_css(color) if color is not None else "", text))

    def add_triad(self, path: str, T: np.ndarray = np.eye(4), *, length: float = 0.1,
                  radius: float | None = None, opacity: float = 1.0) -> None:
        """A frame drawn as three cylinders (x red, y green, z blue) of ``length`` m at pose ``T``."""
        import meshcat.geometry as mg

        radius = length / 30 if radius is None else radius
        node = self.vis[path]
        for k, axis in enumerate("xyz"):
            mat = mg.MeshLambertMaterial(color=AXIS_COLORS[k], opacity=opacity)
            node[axis].set_object(mg.Cylinder(length, radius), mat)
            node[axis].set_transform(_axis_cylinder_pose(k, length))
        node.set_transform(np.asarray(T, dtype=float))
        self._bounds.add(np.asarray(T, float)[:3, 3])

    def add_frames(self, geometry=None, *, length: float = 0.25) -> None:
        """The measurement frame M (origin) and, from a :class:`Geometry`, the robot base S."""
        self.add_triad("frames/M", np.eye(4), length=length)
        self.add_legend(f"frame M (measurement), axes x/y/z = red/green/blue, {length:g} m", AXIS_COLORS[0])
        if geometry is not None:
            self.add_triad("frames/S", geometry.base, length=0.6 * length)
            self.add_legend(f"frame S (robot base), {0.6 * length:g} m triad", AXIS_COLORS[2])

    def add_robot(self, robot, readings=None, *, name: str = "robot", label: str = "home",
                  q: np.ndarray | None = None, color: Sequence[float] | None = None, opacity: float = 1.0,
                  tool_triad: float | None = 0.06) -> np.ndarray:
        """Draw ``robot`` at ten ``readings`` (loops closed) under ``/meshcat/<name>/<label>``.

        ``q`` (25,) skips the loop closure.  ``color`` (RGB 0..1) replaces the URDF colours;
        ``opacity`` < 1 makes a translucent ghost.  Returns the tool pose ``T_M_T`` (4,4).
        Raises :class:`~iwr_calib.errors.ClosureError` when the readings cannot be closed.
        """
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer

        from iwr_calib.model.closure import close_loops

        if q is None:
            readings = robot.home_readings() if readings is None else np.asarray(readings, dtype=float)
            q = close_loops(robot, readings).q
        q = np.asarray(q, dtype=float)
        if q.shape != (robot.model.nq,):
            raise DataError(f"configuration of robot {robot.name!r} needs {robot.model.nq} values, got {q.shape}")
        if not 0 < opacity <= 1:
            raise DataError(f"opacity must be in (0, 1], got {opacity}")
        root = f"{_safe_name(name)}/{_safe_name(label)}"
        if root in self._names:
            raise DataError(f"the scene already has a robot {root!r}: give each configuration its own label")
        self._names.add(root)
        vm = _visual_model(robot, color=color, opacity=None if opacity >= 1 else opacity)
        viz = MeshcatVisualizer(robot.model, None, vm)
        viz.initViewer(viewer=self.vis)
        viz.loadViewerModel(rootNodeName=root)
        viz.display(q)
        data = viz.data
        pin.framesForwardKinematics(robot.model, data, q)
        self._bounds.add([data.oMf[i].translation for i in range(robot.model.nframes)])
        T_M_T = data.oMf[robot.tool_frame].homogeneous.copy()
        if tool_triad:
            self.add_triad(f"{root}/tool", T_M_T, length=tool_triad, opacity=min(1.0, max(opacity, 0.3)))
        return T_M_T

    def add_measured(self, poses, *, labels: Sequence[str] | None = None, name: str = "measured",
                     radius: float = 0.008, triad: float = 0.04, color: int = MEASURED_COLOR) -> None:
        """Measured tool positions (N,3) or poses (N,4,4) in M: spheres, and triads for poses."""
        import meshcat.geometry as mg

        P, R = _positions(poses, "measured tool poses")
        labels = _labels(labels, len(P))
        for i, (p, lab) in enumerate(zip(P, labels)):
            T = np.eye(4)
            T[:3, 3] = p
            if R is not None:
                T[:3, :3] = R[i]
            node = self.vis[f"{_safe_name(name)}/{_safe_name(lab)}"]
            node["point"].set_object(mg.Sphere(radius), mg.MeshLambertMaterial(color=color))
            if R is not None and triad:
                self.add_triad(f"{_safe_name(name)}/{_safe_name(lab)}/triad", np.eye(4), length=triad)
            node.set_transform(T)
        self._bounds.add(P)
        kind = "poses (sphere + triad)" if R is not None and triad else "positions (spheres)"
        self.add_legend(f"{name}: {len(P)} measured tool {kind}", color)

    def add_errors(self, predicted, measured, *, scale: float = DEFAULT_ERROR_SCALE, name: str | None = None,
                   color: int = ERROR_COLOR, markers: bool = True) -> str:
        """Error vectors from predicted to measured tool positions, drawn ``scale`` times longer.

        Each is a line segment from the predicted position p to ``p + scale * (m - p)``, so a
        0.1 mm error is 1 cm long at x100.  Returns the meshcat path (``errors_x100`` by default).
        """
        import meshcat.geometry as mg

        P, _ = _positions(predicted, "predicted tool poses")
        M, _ = _positions(measured, "measured tool poses")
        if P.shape != M.shape:
            raise DataError(f"{len(P)} predicted and {len(M)} measured tool poses: they must pair up")
        if not (np.isfinite(scale) and scale > 0):
            raise DataError(f"error scale must be a positive number, got {scale}")
        E = M - P
        ends = P + scale * E
        name = name or f"errors_x{scale:g}"
        verts = np.empty((2 * len(P), 3), dtype=np.float32)
        verts[0::2] = P
        verts[1::2] = ends
        node = self.vis[_safe_name(name)]
        node.set_object(mg.LineSegments(mg.PointsGeometry(verts.T), mg.LineBasicMaterial(color=color, linewidth=2)))
        if markers:  # thin cylinders too: WebGL draws lines one pixel wide
            for i, (p, e) in enumerate(zip(P, ends)):
                T, n = _segment_pose(p, e)
                if n > 0:
                    node[f"v{i}"].set_object(mg.Cylinder(n, 0.0015), mg.MeshLambertMaterial(color=color))
                    node[f"v{i}"].set_transform(T)
        self._bounds.add(ends)
        err = np.linalg.norm(E, axis=1)
        self.add_legend(f"error vectors predicted -> measured, drawn x{scale:g} "
                        f"(rms {1e3 * np.sqrt(np.mean(err ** 2)):.3g} mm, max {1e3 * err.max():.3g} mm)", color)
        return f"/meshcat/{_safe_name(name)}"

    def set_camera(self, position: Sequence[float] | None = None, target: Sequence[float] | None = None) -> None:
        """Camera at ``position`` looking at ``target`` (both in M, m); default: fit the scene.

        The page sets the camera and the orbit target of meshcat's controls when it loads, so
        dragging turns the view about ``target`` (the centre of the scene by default).
        """
        for v in (position, target):
            if v is not None and (np.shape(v) != (3,) or not np.all(np.isfinite(np.asarray(v, dtype=float)))):
                raise DataError(f"camera position and target must be 3 finite coordinates (m), got {v!r}")
        self._camera = (position, target)

    def _camera_js(self) -> str:
        position, target = self._camera
        lo, hi = self._bounds.lo, self._bounds.hi
        if target is None:
            target = (lo + hi) / 2
        target = np.asarray(target, dtype=float)
        if position is None:
            radius = max(0.3, float(np.linalg.norm(hi - lo)) / 2)
            d = np.array([1.0, 0.8, 0.65])
            position = target + d / np.linalg.norm(d) * 1.8 * radius
        position = np.asarray(position, dtype=float)
        return _CAMERA_JS.format(p=list(map(float, position)), t=list(map(float, target)))

    # -------------------------------------------------------------------------- output
    def object_paths(self) -> list[str]:
        """Meshcat paths of every object in the scene (``/meshcat/...``)."""
        return self.recorder.object_paths()

    def static_html(self) -> str:
        """The scene as one standalone HTML page (meshcat's viewer inlined, no URL to fetch)."""
        self.recorder.extra_js = self._camera_js()
        return self.vis.static_html()

    def save_html(self, path: str | Path, *, overwrite: bool = True) -> Path:
        """Write :meth:`static_html` to ``path``; returns the path.

        Raises :class:`~iwr_calib.errors.OutputError` when the file exists and ``overwrite`` is
        false, or when its directory does not exist.
        """
        path = Path(path)
        if path.exists() and not overwrite:
            raise OutputError(f"{path} exists (use --force to overwrite it)")
        if path.is_dir():
            raise OutputError(f"{path} is a directory, not an HTML file name")
        if not path.parent.is_dir():
            raise OutputError(f"cannot write {path}: directory {path.parent} does not exist")
        try:
            path.write_text(self.static_html(), encoding="utf-8")
        except OSError as err:
            raise OutputError(f"cannot write {path}: {err.strerror or err}") from None
        return path


def _labels(labels, n: int) -> list[str]:
    if labels is None:
        return ["home"] if n == 1 else [f"config{i:03d}" for i in range(n)]
    labels = [str(x) for x in labels]
    if len(labels) != n:
        raise DataError(f"{len(labels)} labels for {n} configurations")
    safe = [_safe_name(x) for x in labels]
    if len(set(safe)) != n:
        dup = sorted({x for x in safe if safe.count(x) > 1})
        raise DataError(f"configuration labels must be unique (as meshcat names): {dup} repeat")
    return labels


def _as_robot(robot):
    from iwr_calib.model.robot import Robot, load_robot

    return robot if isinstance(robot, Robot) else load_robot(robot)


# ----------------------------------------------------------------------------- entry points
def robot_scene(robot, readings_list=None, labels: Sequence[str] | None = None, ghost=None, *,
                measured=None, error_scale: float = DEFAULT_ERROR_SCALE, name: str = "robot",
                ghost_name: str = "nominal", ghost_opacity: float = GHOST_OPACITY, title: str | None = None,
                ) -> RobotScene:
    """A :class:`RobotScene` with ``robot`` at each row of ``readings_list`` (default: home).

    ``robot``/``ghost``: a :class:`~iwr_calib.model.robot.Robot` or a config name/path.  ``ghost``
    (e.g. the nominal robot when ``robot`` is the calibrated one) is drawn translucent at the
    same readings under ``/meshcat/<ghost_name>``.  ``measured`` (one tool position (3,) or pose
    (4,4) in M per configuration) adds the measured tool poses and the error vectors from the
    tool positions ``robot`` predicts, drawn ``error_scale`` times longer.
    """
    robot = _as_robot(robot)
    ghost = None if ghost is None else _as_robot(ghost)
    R = _readings_rows(robot.home_readings() if readings_list is None else readings_list)
    labels = _labels(labels, len(R))
    scene = RobotScene(title or f"iwr-calib: {robot.name}")
    scene.add_frames(robot.geometry)
    if ghost is not None:
        for r, lab in zip(R, labels):
            scene.add_robot(ghost, r, name=ghost_name, label=lab, color=GHOST_COLOR, opacity=ghost_opacity)
        scene.add_legend(f"{ghost_name}: {ghost.name} (ghost, opacity {ghost_opacity:g})", GHOST_COLOR)
    T_pred = np.array([scene.add_robot(robot, r, name=name, label=lab) for r, lab in zip(R, labels)])
    scene.add_legend(f"{name}: {robot.name} (solid), {len(R)} configuration{'s' * (len(R) != 1)}",
                     (0.95, 0.55, 0.1))
    if measured is not None:
        P, Rm = _positions(measured, "measured tool poses")
        if len(P) != len(R):
            raise DataError(f"{len(P)} measured tool poses for {len(R)} configurations: give one per configuration")
        scene.add_measured(measured, labels=labels)
        scene.add_errors(T_pred[:, :3, 3], P, scale=error_scale)
    return scene


def write_robot_html(robot, readings_list, path: str | Path, labels: Sequence[str] | None = None, ghost=None,
                     **options) -> Path:
    """Write an offline meshcat HTML page of ``robot`` at each of ``readings_list`` to ``path``.

    ``readings_list``: (10,) or (N, 10) readings ``[q1..q4, l1..l6]`` (m, rad), or None for home.
    ``labels``: one name per configuration (default ``home`` or ``config000``...).
    ``ghost``: a second robot (e.g. nominal) drawn translucent at the same readings.
    ``options``: those of :func:`robot_scene` (``measured``, ``error_scale``, ``name``,
    ``ghost_name``, ``ghost_opacity``, ``title``) and ``overwrite`` (default True).
    Returns the path written.  Raises :class:`~iwr_calib.errors.UserError` subclasses for bad
    readings (``DataError``, ``ClosureError``) and unwritable paths (``OutputError``).
    """
    overwrite = options.pop("overwrite", True)
    scene = robot_scene(robot, readings_list, labels, ghost, **options)
    return scene.save_html(path, overwrite=overwrite)


def show_robot(config="iwr", readings=None, out: str | Path = "robot.html", **options) -> Path:
    """``iwr-calib show``: write ``out`` showing robot ``config`` (name, path or Robot) at ``readings``.

    ``readings`` None shows the home configuration.  Other options as :func:`write_robot_html`.
    """
    return write_robot_html(config, readings, out, **options)


__all__ = ["RobotScene", "SceneRecorder", "robot_scene", "write_robot_html", "show_robot", "scene_html",
           "viewer_js"]
