"""A meshcat scene of IWR robots, measured targets and error vectors (:class:`RobotScene`).

Scene-tree layout (meshcat paths; ``<label>`` names one configuration, ``pose_07`` for the pose
numbered 7 in the data file)::

    /meshcat/frames/M                      measurement frame M (triad at the origin)
    /meshcat/frames/S                      robot base frame S (triad at T_M_S)
    /meshcat/<name>/<label>/visuals/<geom> a robot (solid), <name> default "robot"
    /meshcat/<name>/<label>/tool           its tool frame T (triad)
    /meshcat/<ghost>/<label>/visuals/...   a translucent ghost (e.g. "nominal", opacity 0.3)
    /meshcat/measured/<label>/point        a measured tool position (sphere) [and /triad for a pose]
    /meshcat/measured/<label>/<target>     a measured target point of that pose (other targets)
    /meshcat/<errors>/<label>              the error vector of that pose, predicted -> measured

Colours are those of :mod:`iwr_calib.present.palette`.  A legend in the page names every layer
and the error scale; the layers can be toggled in meshcat's "Open Controls" panel.  A pose-by-pose
view (:mod:`iwr_calib.present.animation`) folds the ``<label>`` level away: one copy of each
object and a table of poses (:mod:`iwr_calib.present.pose_table`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from iwr_calib.errors import DataError, OutputError
from iwr_calib.present import palette as C
from iwr_calib.present.drawing import (Bounds, axis_cylinder_pose, check_labels, positions, safe_name,
                                       segment_pose, visual_model)
from iwr_calib.present.pose_table import PoseTable
from iwr_calib.present.scene_html import SceneRecorder, import_meshcat

#: error vectors are drawn this many times their length unless told otherwise (README: "x100")
DEFAULT_ERROR_SCALE = 100.0
#: vertical field of view (deg) of meshcat's default camera
CAMERA_FOV_DEG = 75.0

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


class RobotScene:
    """A meshcat scene of IWR robots, measured poses and errors, saved as offline HTML.

    ``scene.vis`` is the underlying :class:`meshcat.Visualizer` (at ``/meshcat``): anything
    meshcat can draw can be added to it.  Nothing is sent anywhere until :meth:`save_html`.
    """

    def __init__(self, title: str = "iwr-calib", *, grid: bool = True) -> None:
        meshcat = import_meshcat()

        self.title = title
        self.recorder = SceneRecorder(title)
        self.vis = meshcat.Visualizer(window=self.recorder)
        self.legend = self.recorder.legend
        self._bounds = Bounds()
        self._bounds.add(np.zeros(3))
        self._camera: tuple = (None, None)
        self._names: set[str] = set()
        self.scripts: list[str] = []  # JavaScript run after the scene is built (``viewer`` in scope)
        self.pose_table: PoseTable | None = None   # a pose-by-pose view's table (present.pose_table), once animated
        self.vis["/Axes"].set_property("visible", False)  # replaced by the labelled frame M
        if not grid:
            self.vis["/Grid"].set_property("visible", False)
        self.vis["/Background"].set_property("top_color", [0.97, 0.97, 0.98])
        self.vis["/Background"].set_property("bottom_color", [0.72, 0.75, 0.80])

    # -------------------------------------------------------------------------- building blocks
    def include_in_view(self, points) -> None:
        """Let the default camera frame these points too (``(n, 3)`` m in M: objects drawn directly through ``vis``)."""
        self._bounds.add(np.asarray(points, float))

    def add_legend(self, text: str, color: int | Sequence[float] | None = None) -> None:
        """One line of the legend (with a colour swatch when ``color`` is given)."""
        self.legend.append((C.css(color) if color is not None else "", text))

    def add_triad(self, path: str, T: np.ndarray = np.eye(4), *, length: float = 0.1,
                  radius: float | None = None, opacity: float = 1.0) -> None:
        """A frame drawn as three cylinders (x red, y green, z blue) of ``length`` m at pose ``T``."""
        import meshcat.geometry as mg

        radius = length / 30 if radius is None else radius
        node = self.vis[path]
        for k, axis in enumerate("xyz"):
            mat = mg.MeshLambertMaterial(color=C.AXIS_COLORS[k], opacity=opacity)
            node[axis].set_object(mg.Cylinder(length, radius), mat)
            node[axis].set_transform(axis_cylinder_pose(k, length))
        node.set_transform(np.asarray(T, dtype=float))

    def add_frames(self, geometry=None, *, length: float = 0.25) -> None:
        """The measurement frame M (origin) and, from a :class:`Geometry`, the robot base S."""
        self.add_triad("frames/M", np.eye(4), length=length)
        self.add_legend(f"frame M (measurement): axes x/y/z red/green/blue, {length:g} m; S (robot base) and "
                        f"T (tool): smaller triads", C.AXIS_COLORS[0])
        if geometry is not None:
            self.add_triad("frames/S", geometry.base, length=0.6 * length)
            self._bounds.add(np.asarray(geometry.base, float)[:3, 3])

    def add_robot(self, robot, readings=None, *, name: str = "robot", label: str = "home",
                  q: np.ndarray | None = None, color: Sequence[float] | None = C.rgb(C.ROBOT),
                  opacity: float = 1.0, tool_triad: float | None = 0.06) -> np.ndarray:
        """Draw ``robot`` at ten ``readings`` (loops closed) under ``/meshcat/<name>/<label>``.

        ``q`` (25,) skips the loop closure.  ``color`` (RGB 0..1, default the palette's robot
        orange; None keeps the URDF colours) paints every visual; ``opacity`` < 1 makes a
        translucent ghost.  Returns the tool pose ``T_M_T`` (4,4).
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
        root = f"{safe_name(name)}/{safe_name(label)}"
        if root in self._names:
            raise DataError(f"the scene already has a robot {root!r}: give each configuration its own label")
        self._names.add(root)
        vm = visual_model(robot, color=color, opacity=None if opacity >= 1 else opacity)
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
                     target: str = "point", radius: float = 0.008, triad: float = 0.04, color: int = C.TARGET,
                     legend: bool = True) -> None:
        """Measured target positions (N,3) or tool poses (N,4,4) in M, one per configuration.

        Each is a sphere at ``/meshcat/<name>/<label>/<target>`` (and, for poses, a triad at
        ``.../triad``).  Rows with a NaN position (target unseen in that pose) are skipped.
        """
        import meshcat.geometry as mg

        P, R = positions(poses, "measured tool poses")
        labels = check_labels(labels, len(P))
        seen = np.all(np.isfinite(P), axis=1)
        for i, (p, lab) in enumerate(zip(P, labels)):
            if not seen[i]:
                continue
            node = self.vis[f"{safe_name(name)}/{safe_name(lab)}"]
            T = np.eye(4)
            T[:3, 3] = p
            node[safe_name(target)].set_object(mg.Sphere(radius), mg.MeshLambertMaterial(color=color))
            node[safe_name(target)].set_transform(T)
            if R is not None and triad:
                T[:3, :3] = R[i]
                self.add_triad(f"{safe_name(name)}/{safe_name(lab)}/triad", T, length=triad)
        self._bounds.add(P)
        if legend:
            kind = "poses (sphere + triad)" if R is not None and triad else "positions (spheres)"
            what = "tool" if target == "point" else f"target {target!r}"
            self.add_legend(f"{name}: {int(seen.sum())} measured {what} {kind}", color)

    def add_errors(self, predicted, measured, *, scale: float = DEFAULT_ERROR_SCALE, name: str | None = None,
                   color: int = C.ERROR_AFTER, markers: bool = True, labels: Sequence[str] | None = None,
                   per_pose: bool = False, legend: str | None = "error vectors predicted -> measured",
                   radius: float = 0.0015) -> str:
        """Error vectors from predicted to measured positions (m, in M), drawn ``scale`` times longer.

        Each goes from the predicted position p to ``p + scale * (m - p)``, so a 0.1 mm error is
        1 cm long at x100.  With ``per_pose`` each vector is its own group
        ``/meshcat/<name>/<label>`` whose transform puts its local y axis along the vector, scaled
        to its length (:func:`~iwr_calib.present.drawing.segment_pose`, y column times the length),
        holding a line and a thin cylinder of unit length: every pose's objects are the same, only
        the transform differs (a pose-by-pose view sends them once, :mod:`~iwr_calib.present.pose_table`);
        a zero vector is not drawn.  Otherwise one LineSegments object at ``/meshcat/<name>`` holds
        them all, with the cylinders (``markers``) under it.  Rows with a NaN are skipped.  Returns
        the meshcat path (``errors_x100`` by default).
        """
        import meshcat.geometry as mg

        P, _ = positions(predicted, "predicted tool poses")
        M, _ = positions(measured, "measured tool poses")
        if P.shape != M.shape:
            raise DataError(f"{len(P)} predicted and {len(M)} measured tool poses: they must pair up")
        if not (np.isfinite(scale) and scale > 0):
            raise DataError(f"error scale must be a positive number, got {scale}")
        named = labels is not None
        labels = check_labels(labels, len(P)) if named else [f"v{i}" for i in range(len(P))]
        ok = np.all(np.isfinite(P) & np.isfinite(M), axis=1)
        E = M - P
        ends = P + scale * E
        name = safe_name(name or f"errors_x{scale:g}")
        node = self.vis[name]

        def lines(a, b):
            verts = np.empty((2 * len(a), 3), dtype=np.float32)
            verts[0::2], verts[1::2] = a, b
            return mg.LineSegments(mg.PointsGeometry(verts.T), mg.LineBasicMaterial(color=color, linewidth=2))

        if not per_pose and ok.any():
            node.set_object(lines(P[ok], ends[ok]))
        for i in np.flatnonzero(ok):
            sub = node[safe_name(labels[i])]
            T, n = segment_pose(P[i], ends[i])
            if per_pose and n > 0:   # unit line and cylinder along y, the group's transform stretched to n
                sub["line"].set_object(lines(np.array([[0, -0.5, 0]]), np.array([[0, 0.5, 0]])))
                sub["shaft"].set_object(mg.Cylinder(1.0, radius), mg.MeshLambertMaterial(color=color))
                S = T.copy()
                S[:3, 1] *= n
                sub.set_transform(S)
            elif markers and n > 0:  # thin cylinders too: WebGL draws lines one pixel wide
                sub.set_object(mg.Cylinder(n, radius), mg.MeshLambertMaterial(color=color))
                sub.set_transform(T)
        err = np.linalg.norm(E[ok], axis=1)
        if legend and err.size:
            self.add_legend(f"{legend}, drawn x{scale:g} (rms {1e3 * np.sqrt(np.mean(err ** 2)):.3g} mm, "
                            f"max {1e3 * err.max():.3g} mm)", color)
        return f"/meshcat/{name}"

    def set_camera(self, position: Sequence[float] | None = None, target: Sequence[float] | None = None) -> None:
        """Camera at ``position`` looking at ``target`` (both in M, m); default: frame the scene.

        The default frames every robot frame origin and measured point drawn (not the scaled error
        vectors): the target is the centre of their bounding box, the distance the one at which
        that box fits meshcat's 75 deg field of view.  Dragging turns the view about ``target``.
        """
        for v in (position, target):
            if v is not None and (np.shape(v) != (3,) or not np.all(np.isfinite(np.asarray(v, dtype=float)))):
                raise DataError(f"camera position and target must be 3 finite coordinates (m), got {v!r}")
        self._camera = (position, target)

    def camera(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, target) of the camera the page starts with (m, in M)."""
        position, target = self._camera
        p0, t0 = self._bounds.frame(CAMERA_FOV_DEG)
        target = t0 if target is None else np.asarray(target, dtype=float)
        position = p0 - t0 + target if position is None else np.asarray(position, dtype=float)
        return position, target

    def _camera_js(self) -> str:
        position, target = self.camera()
        return _CAMERA_JS.format(p=list(map(float, position)), t=list(map(float, target)))

    # -------------------------------------------------------------------------- output
    def object_paths(self) -> list[str]:
        """Meshcat paths of every object in the scene (``/meshcat/...``)."""
        return self.recorder.object_paths()

    def static_html(self) -> str:
        """The scene as one standalone HTML page (meshcat's viewer inlined, no URL to fetch)."""
        self.recorder.extra_js = "\n".join([self._camera_js(), *self.scripts])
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


__all__ = ["RobotScene", "DEFAULT_ERROR_SCALE", "CAMERA_FOV_DEG"]
