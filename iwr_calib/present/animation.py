"""Before/after views that step through the poses one at a time (a meshcat animation).

:func:`pose_scene` draws, for every pose of a data file (named ``pose_07`` by its number in
the file):

* the nominal robot as a translucent grey ghost (``/meshcat/nominal/pose_07``),
* the calibrated robot solid orange (``/meshcat/calibrated/pose_07``),
* the measured target(s) in magenta (``/meshcat/measured/pose_07/point`` for the tool position,
  ``.../<name>`` for other targets), with a triad when the tool pose is measured,
* the error vectors predicted -> measured of the nominal robot (teal, ``/meshcat/errors_before/
  pose_07``) and of the calibrated robot (black, ``/meshcat/errors_after/pose_07``), both drawn
  ``error_scale`` times their length (the scale is written on screen).

With ``animate`` (the default) the view shows one pose at a time (``dwell`` seconds each,
looping; meshcat's Open Controls > Animations panel pauses and scrubs it) and an on-screen label
gives the pose number and its errors in mm and deg.  Then the per-pose subtrees are folded
(:func:`iwr_calib.present.pose_table.compact_layers`): each object is sent once
(``/meshcat/calibrated/visuals/...``, ``/meshcat/measured/point``, ``/meshcat/errors_after``...)
with a table of its transform in every pose, which the page's script applies; meshcat's
animation is the clock (:data:`CLOCK_PATH`).  The page reads its URL fragment:
``view.html#pose=7`` stops at the pose numbered 7, ``#frame=2`` at the third pose drawn,
``#all`` shows every pose at once.  ``animate=False`` draws every pose at once (one subtree per
pose, as listed above).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import Sequence

import numpy as np

from iwr_calib.errors import DataError, UserError
from iwr_calib.present import palette as C
from iwr_calib.present.drawing import as_robot, pose_labels, readings_rows, safe_name
from iwr_calib.present.pose_table import PoseTable, compact_layers
from iwr_calib.present.scene import DEFAULT_ERROR_SCALE, RobotScene
from iwr_calib.family.report_records import Target  # noqa: F401  (the records of the report, re-exported)

DWELL_S = 1.5  # seconds each pose is shown by the animation


def tool_target(measured) -> Target:
    """The tool position (or the position of measured tool poses (N,4,4)) as the single target."""
    M = np.asarray(measured, dtype=float)
    return Target("tool", M[:, :3, 3] if M.ndim == 3 else M)


def _norms(P, M) -> np.ndarray:
    if P is None:
        return np.full(len(M), np.nan)
    return np.linalg.norm(np.asarray(P, float) - np.asarray(M, float), axis=1)


def _fmt(x: float, unit: str, digits: int) -> str:
    return "-" if not np.isfinite(x) else f"{x:.{digits}f} {unit}"


def pose_texts(numbers, targets: Sequence[Target], rot_before=None, rot_after=None, *,
               scale: float = DEFAULT_ERROR_SCALE) -> list[str]:
    """The on-screen label of each pose: its number and its errors before/after (mm, deg)."""
    n = len(numbers)
    out = []
    for i, num in enumerate(numbers):
        lines = [f"pose {num} ({i + 1} of {n})"]
        for t in targets:
            b = 1e3 * _norms(t.before, t.measured)[i]
            a = 1e3 * _norms(t.after, t.measured)[i]
            what = "position error" if t.name == "tool" else f"target {t.name}"
            if not np.isfinite(t.measured[i]).all():
                lines.append(f"{what}: not seen in this pose")
            else:
                lines.append(f"{what}: before {_fmt(b, 'mm', 3)}, after {_fmt(a, 'mm', 4)}")
        if rot_before is not None or rot_after is not None:
            rb = np.degrees(np.asarray(rot_before, float)[i]) if rot_before is not None else np.nan
            ra = np.degrees(np.asarray(rot_after, float)[i]) if rot_after is not None else np.nan
            if np.isfinite(rb) or np.isfinite(ra):
                lines.append(f"orientation error: before {_fmt(rb, 'deg', 4)}, after {_fmt(ra, 'deg', 5)}")
        lines.append(f"error vectors drawn x{scale:g}: teal before, black after")
        out.append("\n".join(lines))
    return out


_ANIMATION_JS = """  (function (texts, numbers, dwell) {
    var table = JSON.parse(document.getElementById("iwr-poses").textContent);
    var label = document.getElementById("iwr-label"), anim = viewer.animator, shown = -1, n = texts.length;
    function f32(b64) {
      var s = atob(b64), b = new Uint8Array(s.length);
      for (var i = 0; i < s.length; i++) b[i] = s.charCodeAt(i);
      return new Float32Array(b.buffer);
    }
    var nodes = table.nodes.map(function (d) {
      return {obj: viewer.scene_tree.find(d.path).object, p: d.p ? f32(d.p) : null, q: d.q ? f32(d.q) : null,
              s: d.s ? f32(d.s) : null, v: d.v || null, own: !!d.own, attach: d.attach};
    });
    nodes.forEach(function (d) { if (d.attach !== undefined) nodes[d.attach].obj.attach(d.obj); });
    function put(o, d, k) {
      if (d.p) o.position.fromArray(d.p, 3 * k);
      if (d.q) o.quaternion.fromArray(d.q, 4 * k);
      if (d.s) o.scale.fromArray(d.s, 3 * k);
      if (d.v) o.visible = d.v.charAt(k) === "1";
    }
    function show(k) {
      if (k === shown) return;
      shown = k;
      for (var i = 0; i < nodes.length; i++) put(nodes[i].obj, nodes[i], k);
      label.textContent = texts[k];
      document.body.dataset.pose = k;
      viewer.set_dirty();
    }
    function now() {
      var t = 0;
      for (var i = 0; i < anim.actions.length; i++) t = Math.max(t, anim.actions[i].time);
      return t;
    }
    var h = decodeURIComponent(location.hash.replace(/^#/, "")), m, k = null;
    if ((m = /^frame=(\\d+)$/.exec(h))) k = Math.min(n - 1, parseInt(m[1], 10));
    if ((m = /^pose=(\\d+)$/.exec(h))) {
      for (var i = 0; i < n; i++) if (numbers[i] === parseInt(m[1], 10)) k = i;
    }
    if (h === "all") {
      anim.pause();
      nodes.forEach(function (d) {
        if (d.attach !== undefined) return;          // cloned with the node it is attached to
        if (d.own) { d.obj.visible = true; return; }
        put(d.obj, d, 0);
        for (var j = 1; j < n; j++) { var c = d.obj.clone(); put(c, d, j); d.obj.parent.add(c); }
      });
      label.textContent = "all " + n + " poses at once (" + texts[0].split("\\n").pop() + ")";
      viewer.set_dirty();
      return;
    }
    if (k !== null) { anim.pause(); anim.seek((k + 0.5) * dwell); show(k); return; }
    show(0);
    (function tick() {
      show(Math.max(0, Math.min(n - 1, Math.floor(now() / dwell))));
      requestAnimationFrame(tick);
    })();
  })(%s, %s, %s);"""

#: the empty scene node whose (trivial) meshcat animation is the view's clock: meshcat's Animations
#: panel plays, pauses and scrubs it, and the page shows the pose of its time
CLOCK_PATH = "pose_clock"


def _animate(scene: RobotScene, numbers, table: PoseTable, texts: list[str], dwell: float) -> None:
    """One pose at a time: the pose table ``table`` in the page, shown by a script that follows a
    meshcat animation of ``len(numbers) * dwell`` seconds (the clock, looping)."""
    import meshcat.animation as ma

    n = len(numbers)
    anim = ma.Animation(default_framerate=1)  # key times in seconds
    for t in (0.0, n * dwell):
        with anim.at_frame(scene.vis, t) as frame:
            frame[CLOCK_PATH].set_property("visible", "boolean", True)
    scene.vis.set_animation(anim, play=True, repetitions=math.inf)
    scene.pose_table = table
    scene.recorder.data["iwr-poses"] = table.to_json()
    scene.scripts.append(_ANIMATION_JS % (json.dumps(texts), json.dumps([int(x) for x in numbers]),
                                          json.dumps(float(dwell))))


def pose_scene(calibrated, readings_list, *, nominal=None, pose_numbers: Sequence[int] | None = None,
               measured=None, targets: Sequence[Target] = (), rot_before=None, rot_after=None,
               error_scale: float = DEFAULT_ERROR_SCALE, animate: bool = True, dwell: float = DWELL_S,
               title: str | None = None, skip_unclosable: bool = True) -> RobotScene:
    """A before/after view of the poses ``readings_list`` (N,10) (see the module docstring).

    ``calibrated``/``nominal``: :class:`~iwr_calib.model.robot.Robot` or config names (the
    nominal ghost is optional).  ``pose_numbers``: the poses' numbers in the data file (default
    1..N).  ``measured``: measured tool positions (N,3) or poses (N,4,4) (the ``tool`` target);
    ``targets``: further :class:`Target` s (NaN where unseen).  ``rot_before``/``rot_after``
    (N,) rad: orientation errors for the label.  Poses whose loops cannot be closed are left out
    (``skip_unclosable``) and named in the legend.  Error vectors are drawn ``error_scale`` times.
    """
    cal = as_robot(calibrated)
    ghost = None if nominal is None else as_robot(nominal)
    R = readings_rows(readings_list)
    n = len(R)
    numbers = list(range(1, n + 1)) if pose_numbers is None else [int(x) for x in pose_numbers]
    if len(numbers) != n or len(set(numbers)) != n:
        raise DataError(f"{len(numbers)} pose numbers for {n} poses: give one distinct number per pose")
    if not (np.isfinite(dwell) and dwell > 0):
        raise DataError(f"dwell must be a positive number of seconds, got {dwell}")
    tgts = ([tool_target(measured)] if measured is not None else []) + list(targets)
    for t in tgts:
        if np.shape(t.measured) != (n, 3):
            raise DataError(f"target {t.name!r}: {np.shape(t.measured)} measured points for {n} poses "
                            "(give one (x, y, z) per pose, NaN when unseen)")
    scene = RobotScene(title or f"iwr-calib: {cal.name}")
    drawn, groups, T_cal, T_nom = draw_pose_robots(scene, cal, R, numbers, nominal=ghost,
                                                   skip_unclosable=skip_unclosable)
    for j, t in enumerate(tgts):
        if t.name == "tool":
            tgts[j] = replace(t, before=T_nom[:, :3, 3] if t.before is None and ghost is not None else t.before,
                              after=T_cal[:, :3, 3] if t.after is None else t.after)
    finish_pose_scene(scene, numbers, drawn, groups, tgts, measured=measured, rot_before=rot_before,
                      rot_after=rot_after, error_scale=error_scale, animate=animate, dwell=dwell,
                      nothing="no pose could be drawn (loops not closable)")
    return scene


def draw_pose_robots(scene: RobotScene, calibrated, readings, numbers: Sequence[int], *, nominal=None,
                     skip_unclosable: bool = True) -> tuple[list[int], list[list[str]], np.ndarray, np.ndarray]:
    """Draw the robot ``calibrated`` (solid, ``/meshcat/calibrated/pose_07``) and the ghost ``nominal``
    (``/meshcat/nominal/pose_07``, optional) at each row of ``readings`` (N,10), named by ``numbers``,
    with the frames of ``calibrated``'s geometry and the legends.  Returns ``(drawn, groups, T_cal,
    T_nom)``: the indices of the poses drawn (poses whose loops cannot be closed are left out when
    ``skip_unclosable``, else raise), the scene paths of each drawn pose, and the tool poses in M of
    the calibrated and nominal robots (N,4,4; NaN where not drawn)."""
    cal = as_robot(calibrated)
    ghost = None if nominal is None else as_robot(nominal)
    R = readings_rows(readings)
    n = len(R)
    labels = pose_labels(numbers)
    scene.add_frames(cal.geometry)
    drawn, missing = [], []
    T_cal = np.full((n, 4, 4), np.nan)
    T_nom = np.full((n, 4, 4), np.nan)
    for i, (r, lab) in enumerate(zip(R, labels)):
        try:
            if ghost is not None:
                T_nom[i] = scene.add_robot(ghost, r, name="nominal", label=lab, color=C.rgb(C.GHOST),
                                           opacity=C.GHOST_OPACITY)
            T_cal[i] = scene.add_robot(cal, r, name="calibrated", label=lab)
            drawn.append(i)
        except UserError:
            if not skip_unclosable:
                raise
            missing.append(int(numbers[i]))
    if ghost is not None:
        scene.add_legend(f"nominal: {ghost.name} as designed (translucent grey ghost)", C.GHOST)
    scene.add_legend(f"calibrated: {cal.name} (solid), {len(drawn)} of {n} pose(s)"
                     + (f"; loops not closable for pose(s) {missing}" if missing else ""), C.ROBOT)
    groups = [[f"calibrated/{labels[i]}"] + ([f"nominal/{labels[i]}"] if ghost is not None else []) for i in drawn]
    return drawn, groups, T_cal, T_nom


def finish_pose_scene(scene: RobotScene, numbers: Sequence[int], drawn: Sequence[int], groups: list[list[str]],
                      tgts: Sequence[Target], *, measured=None, rot_before=None, rot_after=None,
                      error_scale: float = DEFAULT_ERROR_SCALE, animate: bool = True, dwell: float = DWELL_S,
                      nothing: str = "no pose could be drawn") -> None:
    """The part of a pose-by-pose view that does not depend on how robots are drawn.

    ``numbers``: the N poses' numbers; ``drawn``: indices of the poses whose robots were drawn,
    ``groups[k]`` the scene paths of pose ``drawn[k]`` (shown together by the animation).  Adds the
    measured targets ``tgts`` (``measured``: the tool's (N,3) or (N,4,4), for a triad) and their
    error vectors before/after (drawn ``error_scale`` times), the per-pose labels and the animation
    (one pose at a time, ``dwell`` s each) or, without ``animate``, every pose at once.
    """
    n = len(numbers)
    labels = pose_labels(numbers)
    tgts = list(tgts)
    for t in tgts:
        meas = np.asarray(measured, float) if t.name == "tool" and measured is not None else t.measured
        keep = np.zeros(n, bool)
        keep[drawn] = True
        sel = np.where(keep[:, None, None] if meas.ndim == 3 else keep[:, None], meas, np.nan)
        scene.add_measured(sel, labels=labels, target="point" if t.name == "tool" else t.name)
        suffix = "" if t.name == "tool" else f"_{safe_name(t.name)}"
        for pred, name, color, when in ((t.before, "errors_before", C.ERROR_BEFORE, "nominal robot (before)"),
                                        (t.after, "errors_after", C.ERROR_AFTER, "calibrated robot (after)")):
            if pred is None:
                continue
            P = np.where(keep[:, None], np.asarray(pred, float), np.nan)
            scene.add_errors(P, t.measured, scale=error_scale, name=name + suffix, color=color, labels=labels,
                             per_pose=True, legend=f"errors of the {when}, {t.name}")
            for g, i in zip(groups, drawn):
                if np.isfinite(P[i]).all() and np.isfinite(t.measured[i]).all():
                    g.append(f"{name}{suffix}/{labels[i]}")
        for g, i in zip(groups, drawn):
            if np.isfinite(t.measured[i]).all():
                g.append(f"measured/{labels[i]}")
    groups = [sorted(set(g)) for g in groups]
    texts = pose_texts([numbers[i] for i in drawn], [_subset(t, drawn) for t in tgts],
                       None if rot_before is None else np.asarray(rot_before, float)[drawn],
                       None if rot_after is None else np.asarray(rot_after, float)[drawn], scale=error_scale)
    if not drawn:
        scene.recorder.label = nothing
    elif animate and len(drawn) > 1:
        table = compact_layers(scene.recorder, [labels[i] for i in drawn], groups)
        _animate(scene, [numbers[i] for i in drawn], table, texts, dwell)
        scene.add_legend(f"one pose at a time, {dwell:g} s each (Open Controls > Animations to pause); "
                         "add #all to the address to see all poses, #pose=N for pose N")
        scene.recorder.label = texts[0]
    else:
        scene.recorder.label = texts[0] if len(drawn) == 1 else \
            f"all {len(drawn)} poses at once; error vectors drawn x{error_scale:g}: teal before, black after"


def _subset(t: Target, idx) -> Target:
    def sub(a):
        return None if a is None else np.asarray(a, float)[idx]

    return Target(t.name, np.asarray(t.measured, float)[idx], sub(t.before), sub(t.after))


__all__ = ["Target", "tool_target", "pose_scene", "draw_pose_robots", "pose_texts", "finish_pose_scene", "DWELL_S"]
