"""Tests of the pose-by-pose 3-D view (iwr_calib.present.animation), the palette and the camera."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from iwr_calib.errors import DataError
from iwr_calib.model.closure import close_loops
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations
from iwr_calib.present import palette
from iwr_calib.present import view as V
from test_view import BASE_FLAGS, CHROMIUM, GL_FLAGS, by_path, commands_of

NUMBERS = [3, 7, 12]  # pose numbers "of the data file"
OFFSET = np.array([2e-4, -1e-4, 3e-4])  # measured = calibrated robot's tool position + OFFSET (m)


@pytest.fixture(scope="module")
def case():
    robot = load_robot("iwr")
    g = robot.geometry
    dT = np.eye(4)
    dT[:3, 3] = [0.003, -0.002, 0.001]
    cal = robot.with_geometry(g.copy(base=g.base @ dT, A=g.A + [0.002, -0.001, 0.0015]))
    readings = sample_configurations(g, robot.ranges, len(NUMBERS), seed=11).readings()
    T_cal = np.array([close_loops(cal, r).T_M_T for r in readings])
    T_nom = np.array([close_loops(robot, r).T_M_T for r in readings])
    measured = T_cal.copy()
    measured[:, :3, 3] += OFFSET
    scene = V.pose_scene(cal, readings, nominal=robot, pose_numbers=NUMBERS, measured=measured)
    return {"robot": robot, "cal": cal, "readings": readings, "T_cal": T_cal, "T_nom": T_nom,
            "measured": measured, "scene": scene, "html": scene.static_html()}


def matrix(cmd) -> np.ndarray:
    return np.array(cmd["matrix"]).reshape(4, 4).T


def test_palette_has_one_meaning_per_colour():
    values = list(palette.PALETTE.values())
    assert len(set(values)) == len(values)
    assert palette.css(palette.TARGET) == "#d020d0" and palette.hex_int(palette.rgb(palette.ROBOT)) == palette.ROBOT


def pose_table_of(html: str) -> dict:
    """The pose table a page carries (``<script id="iwr-poses">``), its base64 float32 arrays decoded."""
    import base64
    import json

    m = re.search(r'<script type="application/json" id="iwr-poses">(.*?)</script>', html, re.S)
    table = json.loads(m.group(1))
    for node in table["nodes"]:
        for key, width in (("p", 3), ("q", 4), ("s", 3)):
            if key in node:
                node[key] = np.frombuffer(base64.b64decode(node[key]), dtype="<f4").reshape(-1, width).astype(float)
    table["by_path"] = {"/" + "/".join(n["path"]): n for n in table["nodes"]}
    return table


def pose_T(table: dict, path: str, k: int, static: np.ndarray) -> np.ndarray:
    """The transform of node ``path`` in pose ``k``: the table's parts over its static transform ``static``."""
    import pinocchio as pin

    node = table["by_path"][path]
    p, q = static[:3, 3].copy(), pin.Quaternion(static[:3, :3]).coeffs()
    s = np.linalg.norm(static[:3, :3], axis=0)
    p = node["p"][k] if "p" in node else p
    q = node["q"][k] if "q" in node else q
    s = node["s"][k] if "s" in node else s
    T = np.eye(4)
    T[:3, :3] = pin.Quaternion(q[3], *q[:3]).normalized().matrix() * s
    T[:3, 3] = p
    return T


def test_every_object_is_sent_once(case):
    """The robots, measured points and error vectors of all the poses are ONE set of objects (issue 27:
    60 poses were 3,606 objects, 6.4 MB); the colours are the palette's, one per layer."""
    cmds = commands_of(case["html"])
    objects = by_path(cmds, "set_object")
    ngeoms = case["robot"].visual_model.ngeoms
    for layer in ("calibrated", "nominal"):
        assert len([p for p in objects if p.startswith(f"/meshcat/{layer}/visuals/")]) == ngeoms
        assert {f"/meshcat/{layer}/visuals/platform_0", f"/meshcat/{layer}/tool/x"} <= set(objects)
    for path in ("/meshcat/measured/point", "/meshcat/measured/triad/x", "/meshcat/errors_before/shaft",
                 "/meshcat/errors_before/line", "/meshcat/errors_after/shaft", "/meshcat/errors_after/line"):
        assert path in objects, path
    assert not any("pose_" in p for p in objects), "a pose's own copy of an object"
    assert len(objects) == 2 * (ngeoms + 3) + 1 + 3 + 4 + 6   # robots + tool triads, point + triad, errors, frames
    assert sorted(case["scene"].pose_table.folded) == ["calibrated", "errors_after", "errors_before", "measured",
                                                       "nominal"] and case["scene"].pose_table.kept == []

    def color(path):
        return objects[path]["object"]["materials"][0]["color"]
    assert color("/meshcat/errors_before/shaft") == palette.ERROR_BEFORE
    assert color("/meshcat/errors_after/shaft") == palette.ERROR_AFTER
    assert color("/meshcat/measured/point") == palette.TARGET
    assert color("/meshcat/calibrated/visuals/platform_0") == palette.ROBOT
    ghost = objects["/meshcat/nominal/visuals/platform_0"]["object"]["materials"][0]
    assert ghost["color"] == palette.GHOST and ghost["opacity"] == pytest.approx(palette.GHOST_OPACITY)


def test_robots_at_each_pose_are_their_forward_kinematics(case):
    """Pose k of the page's table puts every visual where Pinocchio's forward kinematics of that pose's
    closed loops puts it (calibrated and nominal robot; float32: 1e-6 m, 1e-6 rad); visuals of one body
    ride on one table entry (attached), at the relative pose they have in every pose."""
    import pinocchio as pin

    from iwr_calib.present.drawing import visual_model

    html = case["html"]
    table = pose_table_of(html)
    assert table["n"] == len(NUMBERS)
    transforms = by_path(commands_of(html), "set_transform")
    for layer, robot in (("calibrated", case["cal"]), ("nominal", case["robot"])):
        vm = visual_model(robot)
        gdata = pin.GeometryData(vm)
        data = robot.model.createData()
        attached = 0
        for k, r in enumerate(case["readings"]):
            pin.framesForwardKinematics(robot.model, data, close_loops(robot, r).q)
            pin.updateGeometryPlacements(robot.model, data, vm, gdata)
            world = {}
            for g, go in enumerate(vm.geometryObjects):
                path = f"/meshcat/{layer}/visuals/{go.name}"
                node = table["by_path"].get(path)
                static = matrix(transforms[path])
                if node is not None and "attach" in node:
                    attached += 1
                    parent = "/" + "/".join(table["nodes"][node["attach"]]["path"])
                    T = world[parent] @ np.linalg.inv(matrix(transforms[parent])) @ static
                else:
                    T = pose_T(table, path, k, static) if node is not None else static
                world[path] = T
                want = gdata.oMg[g].homogeneous
                np.testing.assert_allclose(T[:3, 3], want[:3, 3], atol=2e-6)
                np.testing.assert_allclose(T[:3, :3], want[:3, :3], atol=2e-6)
        assert attached >= 3 * len(NUMBERS)          # platform_1, carriage_*_1, hexapod base


def test_error_vectors_drawn_x100(case):
    """Each pose's error vector runs from the predicted tool position p to p + 100 e: the unit line and
    cylinder of /meshcat/errors_*/ stretched by the table (centre p + 50 e, y scaled to 100 |e|,
    along e)."""
    html = case["html"]
    cmds = commands_of(html)
    objects, transforms = by_path(cmds, "set_object"), by_path(cmds, "set_transform")
    table = pose_table_of(html)
    for name in ("errors_after", "errors_before"):
        arr = objects[f"/meshcat/{name}/line"]["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
        np.testing.assert_array_equal(np.frombuffer(arr.data, dtype=np.float32).reshape(-1, 3),
                                      [[0, -0.5, 0], [0, 0.5, 0]])
        assert objects[f"/meshcat/{name}/shaft"]["object"]["geometries"][0]["height"] == 1.0
    for i in range(len(NUMBERS)):
        for name, T in (("errors_after", case["T_cal"]), ("errors_before", case["T_nom"])):
            p = T[i, :3, 3]
            e = case["measured"][i, :3, 3] - p
            S = pose_T(table, f"/meshcat/{name}", i, matrix(transforms[f"/meshcat/{name}"]))
            np.testing.assert_allclose(S[:3, 3], p + 50 * e, atol=2e-6)
            np.testing.assert_allclose(S[:3, 1], 100 * e, rtol=1e-5, atol=1e-8)      # y: along e, 100 |e| long
            np.testing.assert_allclose(np.linalg.norm(S[:3, [0, 2]], axis=0), 1.0, rtol=1e-6)
    assert "drawn x100" in html


def test_measured_poses_at_each_pose(case):
    html = case["html"]
    table = pose_table_of(html)
    transforms = by_path(commands_of(html), "set_transform")
    for i in range(len(NUMBERS)):
        P = pose_T(table, "/meshcat/measured/point", i, matrix(transforms["/meshcat/measured/point"]))
        R = pose_T(table, "/meshcat/measured/triad", i, matrix(transforms["/meshcat/measured/triad"]))
        np.testing.assert_allclose(P[:3, 3], case["measured"][i, :3, 3], atol=2e-6)
        np.testing.assert_allclose(R, case["measured"][i], atol=2e-6)


def test_animation_is_a_clock_of_one_pose_per_dwell(case):
    """meshcat's animation (Open Controls > Animations: play, pause, scrub) is the clock of the view:
    len(poses) * dwell seconds, looping; the page shows pose floor(t / dwell)."""
    cmds = commands_of(case["html"])
    assert cmds[-1]["type"] == "set_animation"  # replayed after the objects
    (anim,) = cmds[-1]["animations"]
    assert anim["path"] == "/meshcat/pose_clock"
    (track,) = anim["clip"]["tracks"]
    times = [k["time"] / anim["clip"]["fps"] for k in track["keys"]]
    assert times == [0.0, V.DWELL_S * len(NUMBERS)] and cmds[-1]["options"]["repetitions"] == float("inf")
    assert "Math.floor(now() / dwell)" in case["html"]


def test_unseen_target_hidden_in_its_pose(case):
    """A target not seen in pose 7: its sphere and error vectors are hidden in pose 7 only."""
    pts = case["measured"][:, :3, 3] + [0.05, 0, 0]
    pts[1] = np.nan
    t = V.Target("sphere_b", pts, before=case["T_nom"][:, :3, 3] + [0.05, 0, 0],
                 after=case["T_cal"][:, :3, 3] + [0.05, 0, 0])
    scene = V.pose_scene(case["cal"], case["readings"], nominal=case["robot"], pose_numbers=NUMBERS,
                         measured=case["measured"], targets=[t])
    table = pose_table_of(scene.static_html())
    for path in ("/meshcat/measured/sphere_b", "/meshcat/errors_after_sphere_b", "/meshcat/errors_before_sphere_b"):
        assert table["by_path"][path]["v"] == "101", path
    assert "v" not in table["by_path"]["/meshcat/measured/point"]


def test_layers_that_differ_between_poses_are_kept_per_pose():
    """Objects that differ between poses (a sphere whose radius changes) cannot be folded: the layer keeps
    one subtree per pose, each visible in its own pose; the other layers are folded."""
    from iwr_calib.present.pose_table import compact_layers

    mg = V._import_meshcat().geometry
    scene = V.RobotScene("t")
    labels = ["pose_01", "pose_02", "pose_03"]
    for k, lab in enumerate(labels):
        T = np.eye(4)
        T[:3, 3] = [k, 0, 0]
        scene.vis[f"blob/{lab}/ball"].set_object(mg.Sphere(0.1 * (k + 1)))
        scene.vis[f"dot/{lab}/ball"].set_object(mg.Sphere(0.1))
        scene.vis[f"dot/{lab}/ball"].set_transform(T)
    table = compact_layers(scene.recorder, labels, [[f"blob/{lab}", f"dot/{lab}"] for lab in labels])
    assert table.folded == ["dot"] and table.kept == ["blob"]
    paths = scene.object_paths()
    assert [p for p in paths if p.startswith("/meshcat/dot")] == ["/meshcat/dot/ball"]
    assert [p for p in paths if p.startswith("/meshcat/blob")] == [f"/meshcat/blob/{lab}/ball" for lab in labels]
    own = [c for c in table.channels if c.own_pose]
    assert [c.path for c in own] == [f"blob/{lab}" for lab in labels]
    assert [list(c.visible) for c in own] == [[True, False, False], [False, True, False], [False, False, True]]
    np.testing.assert_array_equal(table.channel("dot/ball").T[:, :3, 3], [[0, 0, 0], [1, 0, 0], [2, 0, 0]])


def test_label_texts(case):
    texts = V.pose_texts(NUMBERS, [V.Target("tool", case["measured"][:, :3, 3], case["T_nom"][:, :3, 3],
                                            case["T_cal"][:, :3, 3])], rot_before=[0.001, 0.002, 0.003])
    after = 1e3 * np.linalg.norm(OFFSET)
    before = 1e3 * np.linalg.norm(case["measured"][1, :3, 3] - case["T_nom"][1, :3, 3])
    assert texts[1].splitlines()[0] == "pose 7 (2 of 3)"
    assert f"before {before:.3f} mm, after {after:.4f} mm" in texts[1]
    assert f"orientation error: before {np.degrees(0.002):.4f} deg, after -" in texts[1]
    assert texts[1].endswith("error vectors drawn x100: teal before, black after")
    assert "pose 3 (1 of 3)" in case["html"]  # the label the page starts with


def test_targets_with_unseen_poses(case):
    pts = case["measured"][:, :3, 3] + [0.05, 0, 0]
    pts[1] = np.nan  # not seen in pose 7
    t = V.Target("sphere_b", pts, before=case["T_nom"][:, :3, 3] + [0.05, 0, 0],
                 after=case["T_cal"][:, :3, 3] + [0.05, 0, 0])
    scene = V.pose_scene(case["cal"], case["readings"], nominal=case["robot"], pose_numbers=NUMBERS,
                         measured=case["measured"], targets=[t], animate=False)
    paths = set(scene.object_paths())
    assert "/meshcat/measured/pose_03/sphere_b" in paths and "/meshcat/measured/pose_07/sphere_b" not in paths
    assert "/meshcat/errors_after_sphere_b/pose_12/shaft" in paths
    assert "/meshcat/errors_after_sphere_b/pose_07/shaft" not in paths
    assert "set_animation" not in {c["type"] for c in commands_of(scene.static_html())}  # all poses at once
    text = V.pose_texts(NUMBERS, [t])[1]
    assert "target sphere_b: not seen in this pose" in text
    with pytest.raises(DataError, match="sphere_b"):
        V.pose_scene(case["cal"], case["readings"], targets=[V.Target("sphere_b", pts[:2])])
    with pytest.raises(DataError, match="pose numbers"):
        V.pose_scene(case["cal"], case["readings"], pose_numbers=[1, 1, 2])


def test_default_camera_sees_robot_and_targets(case):
    """Every robot frame origin and measured point projects inside an 800x600 view of meshcat's camera."""
    scene = case["scene"]
    eye, target = scene.camera()
    pts = [case["measured"][:, :3, 3]]
    for r in case["readings"]:
        for robot in (case["cal"], case["robot"]):
            import pinocchio as pin

            q = close_loops(robot, r).q
            data = robot.model.createData()
            pin.framesForwardKinematics(robot.model, data, q)
            pts.append([data.oMf[i].translation for i in range(robot.model.nframes)])
    P = np.vstack(pts)
    # look-at camera with M's z up (as meshcat's z-up scene): independent of the scene's own bounds code
    f = (target - eye) / np.linalg.norm(target - eye)
    s = np.cross(f, [0, 0, 1.0])
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    d = P - eye
    z = d @ f
    tan_v = np.tan(np.radians(75 / 2))
    x_ndc = (d @ s) / (z * tan_v * 800 / 600)
    y_ndc = (d @ u) / (z * tan_v)
    assert np.all(z > 0)
    assert np.all(np.abs(x_ndc) < 1) and np.all(np.abs(y_ndc) < 1), (np.abs(x_ndc).max(), np.abs(y_ndc).max())
    assert max(np.abs(x_ndc).max(), np.abs(y_ndc).max()) > 0.25  # framed, not a speck in the middle


# ---------------------------------------------------------------------------- browser
def chromium(url: str, tmp: Path, gl: list[str], *, shot: Path | None = None) -> str:
    args = [str(CHROMIUM), *BASE_FLAGS, *gl, f"--user-data-dir={tmp / 'profile'}"]
    args += [f"--screenshot={shot}"] if shot else ["--dump-dom"]
    proc = subprocess.run([*args, url], capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    return proc.stdout


@pytest.mark.browser
@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium")
def test_browser_two_animation_times(case, tmp_path):
    from PIL import Image

    page = tmp_path / "poses.html"
    page.write_text(case["html"], encoding="utf-8")
    url = page.resolve().as_uri()
    imgs = {}
    for gl in GL_FLAGS:
        for frame in (0, 2):
            shot = tmp_path / f"frame{frame}.png"
            shot.unlink(missing_ok=True)
            chromium(f"{url}#frame={frame}", tmp_path, gl, shot=shot)
            assert shot.exists(), "chromium wrote no screenshot"
            imgs[frame] = np.asarray(Image.open(shot).convert("RGB")).astype(int)
        r, g, b = (imgs[0][..., k] for k in range(3))
        if ((r > 170) & (g > 70) & (g < 180) & (b < 90)).mean() > 1e-3:  # the orange robot is drawn
            break

    def orange(im):
        return (im[..., 0] > 150) & (im[..., 1] > 60) & (im[..., 1] < 190) & (im[..., 2] < 100)

    a, b = imgs[0], imgs[2]
    assert orange(a).mean() > 1e-3 and orange(b).mean() > 1e-3, "no robot visible"
    moved = (np.abs(a - b).sum(axis=2) > 60) & (orange(a) | orange(b))
    assert moved.mean() > 2e-3, f"the two poses look the same ({moved.mean():.2e} of the pixels changed)"
    dom = chromium(f"{url}#frame=2", tmp_path, GL_FLAGS[0])
    label = re.search(r'<div id="iwr-label">([^<]*)</div>', dom)
    assert label and label.group(1).startswith("pose 12 (3 of 3)"), label and label.group(1)
    assert "error vectors drawn x100" in label.group(1)
    dom = chromium(f"{url}#pose=7", tmp_path, GL_FLAGS[0])
    assert re.search(r'<div id="iwr-label">pose 7 \(2 of 3\)', dom)
    dom = chromium(f"{url}#all", tmp_path, GL_FLAGS[0])
    assert re.search(r'<div id="iwr-label">all 3 poses at once', dom)
    shutil.rmtree(tmp_path / "profile", ignore_errors=True)


@pytest.mark.browser
def test_browser_60_pose_view_is_small_and_draws_its_first_frame(case, tmp_path):
    """Issue 27: a 60-pose view was 6.4 MB of 7,638 meshcat commands (a headless first frame took
    minutes). Now: under 1 MB, each object once, and the page reports its first frame
    (``data-first-frame-ms``, what benchmarks/bench_view.py times) with the robot drawn; #all still
    shows every pose. (Moving between poses: test_browser_two_animation_times.)"""
    from _ci import need
    from PIL import Image

    need(CHROMIUM.exists(), "needs /usr/bin/chromium")
    robot, cal = case["robot"], case["cal"]
    readings = sample_configurations(robot.geometry, robot.ranges, 60, seed=5).readings()
    T = np.array([close_loops(cal, r).T_M_T for r in readings])
    T[:, :3, 3] += OFFSET
    html = V.pose_scene(cal, readings, nominal=robot, pose_numbers=list(range(1, 61)), measured=T).static_html()
    cmds = commands_of(html)
    objects = [c for c in cmds if c["type"] == "set_object"]
    assert len(html.encode("utf-8")) < 1_000_000 and len(cmds) < 200 and len(objects) < 70
    page = tmp_path / "view.html"
    page.write_text(html, encoding="utf-8")
    url = page.resolve().as_uri()
    dom = chromium(f"{url}#frame=0", tmp_path, GL_FLAGS[0])
    assert re.search(r'data-first-frame-ms="\d+"', dom), "no first frame"
    assert re.search(r'<div id="iwr-label">pose 1 \(1 of 60\)', dom) and '<div id="iwr-error"' not in dom
    dom = chromium(f"{url}#all", tmp_path, GL_FLAGS[0])
    assert re.search(r'<div id="iwr-label">all 60 poses at once', dom)
    shot = tmp_path / "f0.png"
    chromium(f"{url}#frame=0", tmp_path, GL_FLAGS[0], shot=shot)
    im = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    orange = (im[..., 0] > 150) & (im[..., 1] > 60) & (im[..., 1] < 190) & (im[..., 2] < 100)
    assert orange.mean() > 1e-3, "no robot visible"
    shutil.rmtree(tmp_path / "profile", ignore_errors=True)
