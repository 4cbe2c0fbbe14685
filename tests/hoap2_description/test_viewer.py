"""hoap2_description.viewer against a real meshcat server and a real headless Chromium."""

from __future__ import annotations

import base64
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from hoap2_description import URDF_PATH, home_pose
from hoap2_description.poses import base_pose_on_floor
from hoap2_description.viewer import Viewer, robot_shapes

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"


def test_robot_shapes_cover_every_visual_of_the_urdf():
    visuals = ET.parse(URDF_PATH).getroot().findall("link/visual")
    shapes = robot_shapes()
    assert len(shapes) == len(visuals)
    assert {s.rgba for s in shapes} > {(0.16, 0.32, 0.75, 1.0)}  # the URDF's blue is used


def test_draws_to_a_real_meshcat_server():
    with Viewer() as viewer:
        server = viewer.vis.window.server_proc
        assert server.poll() is None
        assert viewer.url.startswith("http://127.0.0.1:")
        viewer.show_configuration(home_pose(), base_pose_on_floor(home_pose()))
        viewer.show_points("markers", np.random.default_rng(0).normal(size=(20, 3)))
        viewer.show_curve("path", np.column_stack([np.linspace(0, 1, 10), np.zeros((10, 2))]))
        scene = viewer.static_html()  # the server returns the scene it holds
    assert server.poll() is not None  # close() stopped the server it started
    commands = b"".join(base64.b64decode(blob) for blob in re.findall(r"base64,([\w+/=]+)", scene))
    for path in (b"/robot/left_foot_link/", b"/markers", b"/path"):
        assert path in commands


def _screenshot(html: Path, png: Path) -> np.ndarray:
    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                    "--disable-background-networking", "--window-size=640,480",
                    "--virtual-time-budget=3000", f"--screenshot={png}", html.as_uri()],
                   check=True, capture_output=True, timeout=120)
    import matplotlib.image

    return matplotlib.image.imread(png)[..., :3]


def _robot_coloured(image: np.ndarray) -> int:
    """Pixels of the robot's white and grey shells: bright and unsaturated (the background is a
    blue gradient, the grid thin lines)."""
    spread = image.max(axis=2) - image.min(axis=2)
    return int(np.sum((spread < 0.08) & (image.mean(axis=2) > 0.5)))


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="chromium is not installed")
def test_html_replay_shows_the_robot_in_a_browser(tmp_path):
    q = np.tile(home_pose(), (20, 1))
    q[:, 2] += np.linspace(0.0, 0.5, 20)  # right hip pitch swings
    base = np.tile(base_pose_on_floor(home_pose()), (20, 1))
    with Viewer() as viewer:
        viewer.look_at(base[0, :3] * [1, 1, 0.5])
        viewer.animate(30.0, q, base)
        robot_html = viewer.save_html(tmp_path / "robot.html")
    with Viewer(draw_robot=False) as viewer:
        viewer.look_at(base[0, :3] * [1, 1, 0.5])
        empty_html = viewer.save_html(tmp_path / "empty.html")
    assert "<script" in robot_html.read_text()  # self-contained: the viewer's code is inline
    with_robot = _robot_coloured(_screenshot(robot_html, tmp_path / "robot.png"))
    without = _robot_coloured(_screenshot(empty_html, tmp_path / "empty.png"))
    assert with_robot > without + 1000, (with_robot, without)
