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


def test_scene_tree_named_by_pose_numbers(case):
    objects = by_path(commands_of(case["html"]), "set_object")
    for lab in ("pose_03", "pose_07", "pose_12"):
        for path in (f"/meshcat/calibrated/{lab}/visuals/platform_0", f"/meshcat/nominal/{lab}/visuals/platform_0",
                     f"/meshcat/measured/{lab}/point", f"/meshcat/measured/{lab}/triad/x",
                     f"/meshcat/errors_before/{lab}/shaft", f"/meshcat/errors_after/{lab}/line"):
            assert path in objects, path
    assert not any(re.search(r"/(row\d+|v\d+|config\d+)(/|$)", p) for p in objects)
    # colours: the palette's, a different one for each layer
    def color(path):
        return objects[path]["object"]["materials"][0]["color"]
    assert color("/meshcat/errors_before/pose_03/shaft") == palette.ERROR_BEFORE
    assert color("/meshcat/errors_after/pose_03/shaft") == palette.ERROR_AFTER
    assert color("/meshcat/measured/pose_03/point") == palette.TARGET
    assert color("/meshcat/calibrated/pose_03/visuals/platform_0") == palette.ROBOT
    ghost = objects["/meshcat/nominal/pose_03/visuals/platform_0"]["object"]["materials"][0]
    assert ghost["color"] == palette.GHOST and ghost["opacity"] == pytest.approx(palette.GHOST_OPACITY)


def test_error_vectors_drawn_x100(case):
    cmds = commands_of(case["html"])
    objects, transforms = by_path(cmds, "set_object"), by_path(cmds, "set_transform")
    for i, lab in enumerate(("pose_03", "pose_07", "pose_12")):
        for name, T in (("errors_after", case["T_cal"]), ("errors_before", case["T_nom"])):
            p = T[i, :3, 3]
            e = case["measured"][i, :3, 3] - p
            line = objects[f"/meshcat/{name}/{lab}/line"]["object"]
            arr = line["geometries"][0]["data"]["attributes"]["position"]["array"]
            verts = np.frombuffer(arr.data, dtype=np.float32).reshape(-1, 3)
            np.testing.assert_allclose(verts, [p, p + 100 * e], atol=2e-6)
            shaft = objects[f"/meshcat/{name}/{lab}/shaft"]["object"]["geometries"][0]
            assert shaft["height"] == pytest.approx(100 * np.linalg.norm(e), rel=1e-9)
            np.testing.assert_allclose(matrix(transforms[f"/meshcat/{name}/{lab}/shaft"])[:3, 3], p + 50 * e,
                                       atol=1e-9)
    assert "drawn x100" in case["html"]


def test_animation_shows_one_pose_at_a_time(case):
    cmds = commands_of(case["html"])
    assert cmds[-1]["type"] == "set_animation"  # replayed after the objects it animates
    anim = {a["path"]: a["clip"] for a in cmds[-1]["animations"]}
    dwell = V.DWELL_S
    for i, lab in enumerate(("pose_03", "pose_07", "pose_12")):
        for layer in ("calibrated", "nominal", "measured", "errors_before", "errors_after"):
            clip = anim[f"/meshcat/{layer}/{lab}"]
            (track,) = clip["tracks"]
            assert track["name"] == ".visible" and track["type"] == "boolean"
            times = [k["time"] / clip["fps"] for k in track["keys"]]
            np.testing.assert_allclose(times, dwell * np.arange(len(NUMBERS) + 1))
            assert [k["value"] for k in track["keys"]] == [min(k, len(NUMBERS) - 1) == i
                                                            for k in range(len(NUMBERS) + 1)]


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
