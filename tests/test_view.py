"""Tests of the offline meshcat scenes (iwr_calib.present.view): HTML content, layout, errors, browser render."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import umsgpack
from _ci import need

from iwr_calib.present import view as V
from iwr_calib.model.closure import close_loops
from iwr_calib.errors import ClosureError, DataError, OutputError, UserError
from iwr_calib.model.robot import load_robot
from iwr_calib.model.workspace import sample_configurations

CHROMIUM = Path("/usr/bin/chromium")
# what the pages may contain that looks like a URL but is never fetched (XML namespaces)
NAMESPACE_URLS = {"http://www.w3.org/1999/xhtml", "http://www.w3.org/2000/svg"}
N_CONFIGS = 3


@pytest.fixture(scope="module")
def robot():
    return load_robot("iwr")


@pytest.fixture(scope="module")
def pair(robot):
    """Nominal robot, a perturbed one (base moved, A_i moved) and readings/measurements of it."""
    g = robot.geometry
    dT = np.eye(4)
    dT[:3, 3] = [0.003, -0.002, 0.001]
    perturbed = robot.with_geometry(g.copy(base=g.base @ dT, A=g.A + [0.002, -0.001, 0.0015]))
    readings = sample_configurations(g, robot.ranges, N_CONFIGS, seed=3).readings()
    measured = np.array([close_loops(perturbed, r).T_M_T for r in readings])
    return perturbed, readings, measured


def commands_of(html: str) -> list[dict]:
    """Decode the meshcat commands embedded in a page written by iwr_calib.present.view."""
    block = html[html.index("var commands = ["):]
    block = block[:block.index("];")]
    return [umsgpack.unpackb(base64.b64decode(s)) for s in re.findall(r'"([A-Za-z0-9+/=]+)"', block)]


def inlined_viewer(html: str) -> str:
    """The viewer's JavaScript a page carries (gzip, base64 in ``<script id="iwr-viewer-gz">``)."""
    import gzip

    m = re.search(r'<script id="iwr-viewer-gz" type="application/octet-stream">([A-Za-z0-9+/=]+)</script>', html)
    return gzip.decompress(base64.b64decode(m.group(1))).decode("utf-8")


def by_path(cmds: list[dict], kind: str) -> dict[str, dict]:
    return {c["path"]: c for c in cmds if c["type"] == kind}


def external_urls(html: str) -> set[str]:
    return set(re.findall(r"""https?://[^\s"'<>()\\]+""", html)) - NAMESPACE_URLS


# ---------------------------------------------------------------------------- HTML content
def test_home_html_is_standalone(robot, tmp_path, monkeypatch):
    meshcat = V._import_meshcat()

    def no_server(*a, **k):
        raise AssertionError("a meshcat server was started")

    monkeypatch.setattr(meshcat.visualizer, "start_zmq_server_as_subprocess", no_server)
    path = V.write_robot_html(robot, None, tmp_path / "home.html")
    assert path == tmp_path / "home.html"
    html = path.read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>") and "MeshCat.Viewer" in html
    viewer = inlined_viewer(html)               # meshcat's viewer (three.js) is inlined, gzip-compressed
    assert viewer == V.viewer_js() and len(viewer) > 500_000 and len(html) < 0.45 * len(viewer)
    assert external_urls(html) == set() and external_urls(viewer) == set(), "the page would fetch from the network"
    assert not re.search(r"""<(script|link|img)[^>]+(src|href)\s*=""", html), "the page loads external files"
    cmds = commands_of(html)
    objects = by_path(cmds, "set_object")
    expected = {"/meshcat/frames/M/x", "/meshcat/frames/M/z", "/meshcat/frames/S/y", "/meshcat/robot/home/tool/x",
                "/meshcat/robot/home/visuals/platform_0", "/meshcat/robot/home/visuals/hexapod_base_0",
                "/meshcat/robot/home/visuals/S_0"}
    expected |= {f"/meshcat/robot/home/visuals/leg{i}_cylinder_0" for i in range(1, 7)}
    assert expected <= set(objects)
    assert len([p for p in objects if "/visuals/" in p]) == robot.visual_model.ngeoms
    # the tool triad sits at the tool pose of the home configuration
    T = np.array(by_path(cmds, "set_transform")["/meshcat/robot/home/tool"]["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(T, close_loops(robot, robot.home_readings()).T_M_T, atol=1e-9)
    assert "frame M (measurement)" in html and "iwr-calib: iwr" in html


def test_home_scene_camera_and_paths(robot):
    scene = V.robot_scene(robot)
    paths = scene.object_paths()
    assert "/meshcat/robot/home/visuals/platform_0" in paths and "/meshcat/frames/M/x" in paths
    html = scene.static_html()
    m = re.search(r"\}\)\((\[[^\]]*\]), (\[[^\]]*\])\);", html)
    position, target = (np.array(json.loads(g)) for g in m.groups())
    assert np.linalg.norm(position - target) > 0.5
    assert -0.7 < target[2] < 0.1  # the centre of the robot, which hangs below M at home
    assert scene.static_html() == html  # the scene is kept, not consumed


def test_nominal_vs_perturbed(robot, pair, tmp_path):
    perturbed, readings, measured = pair
    labels = [f"pose {i}" for i in range(N_CONFIGS)]
    path = V.write_robot_html(perturbed, readings, tmp_path / "pair.html", labels=labels, ghost=robot,
                              measured=measured, name="calibrated", ghost_name="nominal")
    html = path.read_text(encoding="utf-8")
    assert external_urls(html) == set()
    cmds = commands_of(html)
    objects, transforms = by_path(cmds, "set_object"), by_path(cmds, "set_transform")
    for lab in ("pose_0", "pose_1", "pose_2"):
        assert f"/meshcat/calibrated/{lab}/visuals/platform_0" in objects
        assert f"/meshcat/nominal/{lab}/visuals/platform_0" in objects
        assert f"/meshcat/measured/{lab}/point" in objects
        assert f"/meshcat/measured/{lab}/triad/x" in objects
    # ghost translucent at 0.3, calibrated robot opaque
    ghost_mat = objects["/meshcat/nominal/pose_0/visuals/platform_0"]["object"]["materials"][0]
    solid_mat = objects["/meshcat/calibrated/pose_0/visuals/platform_0"]["object"]["materials"][0]
    assert ghost_mat["transparent"] and ghost_mat["opacity"] == pytest.approx(0.3)
    assert not solid_mat["transparent"] and solid_mat["opacity"] == 1.0
    # error vectors: from the predicted tool position, 100 times the error long
    errors = objects["/meshcat/errors_x100"]["object"]
    assert errors["object"]["type"] == "LineSegments"
    pos = errors["geometries"][0]["data"]["attributes"]["position"]
    verts = np.frombuffer(pos["array"].data, dtype=np.float32).reshape(-1, 3)
    pred = np.array([close_loops(perturbed, r).T_M_T[:3, 3] for r in readings])
    np.testing.assert_allclose(verts[0::2], pred, atol=1e-6)
    np.testing.assert_allclose(verts[1::2], pred + 100 * (measured[:, :3, 3] - pred), atol=1e-5)
    assert "drawn x100" in html
    # the ghost (nominal) and the calibrated robot differ where the geometry differs
    tn = np.array(transforms["/meshcat/nominal/pose_0/visuals/S_0"]["matrix"]).reshape(4, 4).T
    tc = np.array(transforms["/meshcat/calibrated/pose_0/visuals/S_0"]["matrix"]).reshape(4, 4).T
    np.testing.assert_allclose(tc[:3, 3] - tn[:3, 3], [0.003, -0.002, 0.001], atol=1e-12)
    # the base triad follows the calibrated base
    np.testing.assert_allclose(np.array(transforms["/meshcat/frames/S"]["matrix"]).reshape(4, 4).T,
                               perturbed.geometry.base)


def test_zero_errors_and_position_measurements(robot, pair):
    perturbed, readings, measured = pair
    scene = V.robot_scene(robot, readings[:2], ghost=perturbed, measured=measured[:2, :3, 3], error_scale=50)
    paths = scene.object_paths()
    assert "/meshcat/errors_x50" in paths and "/meshcat/measured/config000/point" in paths
    assert not any(p.startswith("/meshcat/measured/config000/triad") for p in paths)  # positions: no triad


def test_show_robot_entry_point(tmp_path):
    out = V.show_robot("thesis_dh", out=tmp_path / "robot.html")
    html = out.read_text(encoding="utf-8")
    assert "/meshcat/robot/home/visuals/platform_0" in {c["path"] for c in commands_of(html)}
    assert "thesis_dh" in html


def test_recorder_keeps_final_state():
    scene = V.RobotScene("t")
    mg = V._import_meshcat().geometry
    scene.vis["a/b"].set_object(mg.Sphere(0.1))
    scene.vis["a/b"].set_property("visible", False)
    scene.vis["a/b"].set_object(mg.Box([0.1, 0.1, 0.1]))  # replaces the sphere and its properties
    scene.vis["a/c"].set_object(mg.Sphere(0.1))
    scene.vis["a/c"].delete()
    assert [p for p in scene.object_paths() if p.startswith("/meshcat/a")] == ["/meshcat/a/b"]
    cmds = [c for c in commands_of(scene.static_html()) if c["path"].startswith("/meshcat/a")]
    assert [c["type"] for c in cmds] == ["set_object"]
    assert cmds[0]["object"]["geometries"][0]["type"] == "BoxGeometry"
    with pytest.raises(RuntimeError, match="offline"):
        scene.vis.open()


# ---------------------------------------------------------------------------- user errors
def test_user_errors(robot, pair, tmp_path):
    perturbed, readings, measured = pair
    with pytest.raises(DataError, match="10 readings"):
        V.write_robot_html(robot, np.zeros(7), tmp_path / "x.html")
    with pytest.raises(DataError, match="unique"):
        V.write_robot_html(robot, readings[:2], tmp_path / "x.html", labels=["a", "a"])
    with pytest.raises(DataError, match="2 labels for 3"):
        V.write_robot_html(robot, readings, tmp_path / "x.html", labels=["a", "b"])
    with pytest.raises(DataError, match="one per configuration"):
        V.write_robot_html(robot, readings, tmp_path / "x.html", measured=measured[:2])
    with pytest.raises(DataError, match="shape"):
        V.write_robot_html(robot, readings, tmp_path / "x.html", measured=np.zeros((3, 2)))
    bad = robot.home_readings()
    bad[4:] = 2.0  # legs far too long for the platform
    with pytest.raises(ClosureError):
        V.write_robot_html(robot, bad, tmp_path / "x.html")
    with pytest.raises(OutputError, match="does not exist"):
        V.write_robot_html(robot, None, tmp_path / "missing" / "x.html")
    (tmp_path / "old.html").write_text("keep")
    with pytest.raises(OutputError, match="exists"):
        V.write_robot_html(robot, None, tmp_path / "old.html", overwrite=False)
    assert (tmp_path / "old.html").read_text() == "keep"
    with pytest.raises(DataError):
        V.RobotScene().set_camera(position=[1, 2])
    assert issubclass(DataError, UserError) and issubclass(OutputError, UserError)


# ---------------------------------------------------------------------------- browser
BASE_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
              "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=800,600",
              "--virtual-time-budget=5000"]
# WebGL in software: SwiftShader must be opted in to (the silent fallback is deprecated)
GL_FLAGS = [["--enable-unsafe-swiftshader"], ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]]


def screenshot(page: Path, tmp: Path, gl_flags: list[str]) -> np.ndarray:
    from PIL import Image

    shot = tmp / f"{page.stem}.png"
    shot.unlink(missing_ok=True)
    cmd = [str(CHROMIUM), *BASE_FLAGS, *gl_flags, f"--user-data-dir={tmp / 'profile'}", f"--screenshot={shot}",
           page.resolve().as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    assert shot.exists(), f"chromium wrote no screenshot (exit {proc.returncode}):\n{proc.stderr[-2000:]}"
    return np.asarray(Image.open(shot).convert("RGB")).astype(int)


def robot_pixels(img: np.ndarray) -> dict:
    """Statistics of the part of a screenshot below the legend."""
    sub = img[img.shape[0] // 4:]
    r, g, b = sub[..., 0], sub[..., 1], sub[..., 2]
    return {"orange": float(((r > 170) & (g > 70) & (g < 180) & (b < 90)).mean()),  # the URDF's orange links
            "colours": len(np.unique(sub.reshape(-1, 3), axis=0)), "std": float(sub.std())}


@pytest.mark.browser
def test_browser_renders_robot(robot, pair, tmp_path):
    need(CHROMIUM.exists(), "needs /usr/bin/chromium (Debian package 'chromium'; .ci/run installs it)")
    perturbed, readings, measured = pair
    pages = [V.write_robot_html(robot, None, tmp_path / "home.html"),
             V.write_robot_html(perturbed, readings, tmp_path / "pair.html", ghost=robot, measured=measured)]
    for page in pages:
        for gl in GL_FLAGS:
            stats = robot_pixels(screenshot(page, tmp_path, gl))
            if stats["orange"] > 0:
                break
        assert stats["colours"] > 200 and stats["std"] > 10, f"{page.name}: blank screenshot {stats}"
        assert stats["orange"] > 1e-3, f"{page.name}: no robot visible {stats}"
    shutil.rmtree(tmp_path / "profile", ignore_errors=True)
