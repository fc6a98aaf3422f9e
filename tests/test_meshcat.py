"""Meshcat scenes and HTML recordings, rendered in a real headless browser.

The browser test needs Chromium (Debian: ``apt-get install -y chromium``); without it that test is
skipped and says so. It renders a recording with software WebGL, takes a screenshot and finds
the object by its colour where the camera model says it must be.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Meshcat, MeshcatParams

from hierplan.execution.controller import ControllerParams
from hierplan.execution.handmade import push_plan, push_scenario, tilt_plan, tilt_scenario
from hierplan.execution.plan_reader import parse_plan
from hierplan.execution.simulate import simulate
from hierplan.geometry import ConvexPolygon, transform_points
from hierplan.viz.meshcat_scene import (
    CAMERA_ASPECT,
    CAMERA_FOV_DEG,
    ScenarioScene,
    X_planar,
    camera_placement,
    prism_mesh,
)
from hierplan.viz.recording import plan_keyframes, record_execution, record_plan


@pytest.fixture(scope="module")
def meshcat() -> Meshcat:
    return Meshcat(MeshcatParams(show_stats_plot=False))


def test_planar_pose_drawn_in_the_xz_plane_like_the_plant():
    X = np.array([0.3, -0.1, 2.0])
    p_O = np.array([[0.05, 0.02], [-0.1, 0.3]])
    for p, w in zip(p_O, transform_points(X, p_O), strict=True):
        np.testing.assert_allclose(X_planar(X).multiply([p[0], 0.0, p[1]]), [w[0], 0.0, w[1]])


def test_prism_mesh_is_closed_and_faces_outward():
    V = np.array([[0.0, 0.0], [0.2, 0.0], [0.25, 0.1], [0.0, 0.15]])
    pts, faces = prism_mesh(V, 0.1)
    assert pts.shape == (3, 8) and faces.shape == (3, 2 * (4 - 2) + 2 * 4)
    # divergence theorem: sum over faces of p_a . (p_b x p_c) / 6 is the enclosed volume
    a, b, c = (pts[:, faces[k]] for k in range(3))
    volume = float(np.sum(np.einsum("ij,ij->j", a, np.cross(b.T, c.T).T))) / 6.0
    area = ConvexPolygon(V).area
    assert volume == pytest.approx(area * 0.1)
    # every edge is shared by exactly two faces (closed)
    edges = {}
    for f in faces.T:
        for i in range(3):
            e = tuple(sorted((int(f[i]), int(f[(i + 1) % 3]))))
            edges[e] = edges.get(e, 0) + 1
    assert set(edges.values()) == {2}


def test_scene_has_every_part(meshcat, tumble):
    scene = ScenarioScene(meshcat, tumble, prefix="/test_scene")
    for path in (
        "/test_scene/object",
        "/test_scene/goal",
        "/test_scene/obstacles/table",
        "/test_scene/obstacles/block",
        "/test_scene/fingers/0",
        "/test_scene/fingers/1",
        "/test_scene/forces/1/shaft/cylinder",
    ):
        assert meshcat.HasPath(path), path
    scene.set_forces([[0.0, 0.1], None], [[1.0, 0.0], None])
    meshcat.Delete("/test_scene")


def test_plan_keyframes_follow_the_plan():
    sc = tilt_scenario()
    plan = parse_plan(tilt_plan(sc))
    params = ControllerParams()
    frames = plan_keyframes(sc, plan, params, finger_radius=0.005, fps=30.0)
    t = np.array([f[0] for f in frames])
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(frames[0][1], plan.steps[0].X_WO)
    np.testing.assert_allclose(frames[-1][1], plan.steps[-1].X_WO)
    poly = sc.object.polygon
    lowest = min(f[1][2] for f in frames)
    assert lowest == pytest.approx(-0.35)
    for _, X, centres, pts, _ in frames:
        if pts[0] is None:
            continue
        # the drawn finger touches the object: its centre is a finger radius off the contact
        assert float(np.hypot(*(centres[0] - pts[0]))) == pytest.approx(0.005, abs=1e-9)
        p_O = np.linalg.solve(
            np.array([[math.cos(X[2]), -math.sin(X[2])], [math.sin(X[2]), math.cos(X[2])]]),
            pts[0] - X[:2],
        )
        assert p_O[0] == pytest.approx(poly.vertices[3, 0])  # on the left edge e3


# --------------------------------------------------------------------- the real browser


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _screenshot(html: Path, png: Path, budget_ms: int) -> np.ndarray:
    import matplotlib.image

    browser = _chromium()
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--hide-scrollbars",
        "--window-size=800,600",
        f"--virtual-time-budget={budget_ms}",
        f"--screenshot={png}",
        html.resolve().as_uri(),
    ]
    subprocess.run(cmd, check=True, timeout=120, capture_output=True)
    return (matplotlib.image.imread(png)[..., :3] * 255).astype(int)


def _object_pixels(img: np.ndarray) -> np.ndarray:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 150) & (g > 60) & (g < 150) & (b < 90)  # the object's orange (0.85, 0.45, 0.15)


def _project(sc, p_W: np.ndarray, width: int = 800, height: int = 600, y: float = -0.05):
    """Pixel of world planar point ``p_W`` at depth ``y`` for the scene's camera."""
    cx, cy, d = camera_placement(sc, CAMERA_FOV_DEG, CAMERA_ASPECT)
    tan_v = math.tan(math.radians(0.5 * CAMERA_FOV_DEG))
    depth = d + y
    u = (p_W[0] - cx) / (depth * tan_v * CAMERA_ASPECT)
    v = (p_W[1] - cy) / (depth * tan_v)
    return np.array([(u + 1) / 2 * width, (1 - v) / 2 * height])


@pytest.mark.skipif(
    _chromium() is None, reason="no chromium on PATH (Debian: apt-get install -y chromium)"
)
def test_recordings_render_in_headless_chromium_showing_the_object(tmp_path):
    sc = push_scenario()
    plan = parse_plan(push_plan(sc))
    plan_html = record_plan(sc, plan, tmp_path / "plan.html")
    result = simulate(sc, plan)
    exec_html = record_execution(sc, result, tmp_path / "execution.html")
    assert plan_html.stat().st_size > 100_000 and "<html" in plan_html.read_text()[:2000].lower()

    # plan.html on load: the object at the start pose
    img = _screenshot(plan_html, tmp_path / "plan.png", 100)
    mask = _object_pixels(img)
    ys, xs = np.nonzero(mask)
    assert mask.sum() > 500, "no object in the rendered plan"
    np.testing.assert_allclose([xs.mean(), ys.mean()], _project(sc, sc.X_WO_start[:2]), atol=15)

    # execution.html after the whole animation: the object where the simulation left it
    # (0.1 m, about 60 pixels, right of the start)
    img = _screenshot(exec_html, tmp_path / "execution.png", int(1000 * result.sim_time) + 3000)
    mask = _object_pixels(img)
    ys, xs = np.nonzero(mask)
    assert mask.sum() > 500, "no object in the rendered execution"
    end = _project(sc, result.X_final[:2])
    np.testing.assert_allclose([xs.mean(), ys.mean()], end, atol=15)
    assert end[0] - _project(sc, sc.X_WO_start[:2])[0] > 40


def test_live_view_follows_the_simulation(meshcat):
    from hierplan.execution.simulate import SimulationParams
    from hierplan.viz.meshcat_scene import add_live_view

    sc = push_scenario()
    r = simulate(sc, parse_plan(push_plan(sc)), add_systems=add_live_view(meshcat, sc))
    assert r.success
    assert meshcat.HasPath("/hierplan/object") and meshcat.HasPath("/hierplan/fingers/0")
    assert SimulationParams().realtime_rate == 0.0  # the hook alone does not pace the run
