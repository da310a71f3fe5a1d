"""Contact in the views: environment objects and force arrows in the viewer and its replays, the plot's contact panel."""

from __future__ import annotations

import base64
import gzip
import re
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import vsa_pin
from vsa_pin import controllers as C

from .browser import wait_for
from .helpers import ROBOTS

WALL = {"name": "wall", "shape": "plane", "normal": [1, 0, 0], "offset": -0.2, "stiffness": 1e4}


def _pendulum(*objects: dict[str, Any]) -> vsa_pin.VSARobot:
    """A fresh stiff pendulum (bob: a sphere r = 0.05 m at 0.5 m below the hinge) with these objects."""
    robot = vsa_pin.load_robot(ROBOTS / "pendulum_stiff.yaml")
    for obj in objects:
        robot.environment.add(**obj)
    return robot


def _swing(robot: vsa_pin.VSARobot, duration: float = 0.5, kp: float = 5.0, q_des: float = 0.0) -> vsa_pin.SimLog:
    """The pendulum swung from hanging at 3 rad/s towards −x (where WALL stands)."""
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0], dq=[3.0])
    ctrl = C.LinkSideController(robot, kp=kp, kd=0.5, q_des=[q_des])
    return vsa_pin.simulate(plant, ctrl, duration, control_rate=1000, progress=False)


def _commands(html: str) -> list[dict[str, Any]]:
    """The meshcat commands of a page (replay or ``static_html``), decoded."""
    import umsgpack

    out = []
    for url in re.findall(r'"(data:application/(?:octet-binary|gzip);base64,[^"]*)"', html):
        raw = base64.b64decode(url.split(",", 1)[1])
        out.append(umsgpack.unpackb(gzip.decompress(raw) if url.startswith("data:application/gzip") else raw))
    return out


def _by_path(commands: list[dict[str, Any]], kind: str) -> dict[str, list[dict[str, Any]]]:
    """Commands of one kind by path (without meshcat's ``/meshcat/`` prefix), in order."""
    out: dict[str, list[dict[str, Any]]] = {}
    for c in commands:
        if c["type"] == kind:
            out.setdefault(c["path"].removeprefix("/meshcat/"), []).append(c)
    return out


def _matrix(command: dict[str, Any]) -> np.ndarray:
    return np.array(command["matrix"], dtype=float).reshape(4, 4).T


def _tracks(commands: list[dict[str, Any]]) -> dict[tuple[str, str], list[Any]]:
    """The replay's animation: (path, property) → the values, frame by frame."""
    out: dict[tuple[str, str], list[Any]] = {}
    for c in commands:
        if c["type"] == "set_animation":
            for a in c["animations"]:
                for track in a["clip"]["tracks"]:
                    keys = sorted(track["keys"], key=lambda k: k["time"])
                    out[(a["path"].removeprefix("/meshcat/"), track["name"])] = [k["value"] for k in keys]
    return out


@pytest.fixture(scope="module")
def contact_log() -> vsa_pin.SimLog:
    log = _swing(_pendulum(WALL))
    assert np.linalg.norm(log.contact_force, axis=2).max() > 10.0  # the bob hits the wall
    return log


# ------------------------------------------------------------------ plot


def test_plot_has_a_contact_panel_exactly_when_the_arm_touched(contact_log):
    """plot_log adds one panel "contact force [N]" for a run with contact, none for a run without objects or whose objects were never touched."""
    import matplotlib.pyplot as plt

    from vsa_pin.plotting import plot_log

    without = _swing(_pendulum())
    untouched = _swing(_pendulum({**WALL, "offset": -5.0}))
    assert without.contact_force.shape[1] == 0 and untouched.contact_force.shape[1] == 1
    assert not np.any(untouched.contact_peak > 0)
    figures = {name: plot_log(log) for name, log in (("contact", contact_log), ("without", without), ("untouched", untouched))}
    counts = {name: len(fig.axes) for name, fig in figures.items()}
    assert counts == {"contact": 4, "without": 3, "untouched": 3}
    labels = [ax.get_ylabel() for ax in figures["contact"].axes]
    assert labels.count("contact force [N]") == 1
    panel = figures["contact"].axes[labels.index("contact force [N]")]
    assert [t.get_text() for t in panel.get_legend().get_texts()][0] == "wall"
    top = max(float(np.max(line.get_ydata())) for line in panel.get_lines())
    assert top == pytest.approx(float(np.max(contact_log.contact_peak)))
    assert all("contact force [N]" not in [ax.get_ylabel() for ax in figures[n].axes] for n in ("without", "untouched"))
    for fig in figures.values():
        plt.close(fig)


# ------------------------------------------------------------------ viewer


def test_viewer_draws_every_shape_in_the_world(tmp_path):
    """Each environment object is a node vsa_pin/environment/<name> with meshcat geometry of its shape, placed at its pose; a plane's thin box has its top face on n·x = offset."""
    import trimesh

    trimesh.creation.box(extents=[0.1, 0.1, 0.1]).export(tmp_path / "cube.stl")
    trimesh.creation.icosphere(radius=0.05).export(tmp_path / "ball.obj")
    objects = [
        {**WALL, "color": [0.2, 0.3, 0.4, 1.0]},
        {"name": "block", "shape": "box", "size": [0.1, 0.2, 0.05], "xyz": [0.5, 0, -0.4], "rpy": [0, 0, 0.5], "stiffness": 1e4},
        {"name": "ball", "shape": "sphere", "radius": 0.05, "xyz": [0.3, 0, -0.4], "stiffness": 1e4},
        {"name": "pill", "shape": "capsule", "radius": 0.03, "length": 0.2, "xyz": [0.3, 0.2, -0.4], "stiffness": 1e4},
        {"name": "can", "shape": "cylinder", "radius": 0.03, "length": 0.2, "xyz": [0.3, -0.2, -0.4], "stiffness": 1e4},
        {"name": "cube", "shape": "mesh", "file": str(tmp_path / "cube.stl"), "scale": 2.0, "xyz": [0, 0.4, -0.4], "stiffness": 1e4},
        {"name": "rock", "shape": "mesh", "file": str(tmp_path / "ball.obj"), "xyz": [0, -0.4, -0.4], "stiffness": 1e4},
    ]
    robot = _pendulum(*objects)
    with vsa_pin.Viewer(robot, quiet=True) as v:
        commands = _commands(v.vis.static_html())
    made = _by_path(commands, "set_object")
    placed = {path: _matrix(cs[-1]) for path, cs in _by_path(commands, "set_transform").items()}
    geometry = {path: cs[-1]["object"]["geometries"][0] for path, cs in made.items()}
    env = "vsa_pin/environment"
    kinds = {path.removeprefix(env + "/"): g["type"] for path, g in geometry.items() if path.startswith(env)}
    assert kinds == {
        "wall/plane": "BoxGeometry", "block/box": "BoxGeometry", "ball/sphere": "SphereGeometry",
        "pill/cylinder": "CylinderGeometry", "pill/end0": "SphereGeometry", "pill/end1": "SphereGeometry",
        "can/cylinder": "CylinderGeometry", "cube/mesh": "_meshfile", "rock/mesh": "_meshfile",
    }
    assert [geometry[f"{env}/{n}/mesh"]["format"] for n in ("cube", "rock")] == ["stl", "obj"]
    assert np.allclose(placed[f"{env}/cube/mesh"], np.diag([2.0, 2.0, 2.0, 1.0]))
    for obj in robot.environment:
        if obj.shape != "plane":
            assert np.allclose(placed[f"{env}/{obj.name}"], obj.pose.homogeneous), obj.name
    assert [geometry[f"{env}/block/box"][k] for k in ("width", "height", "depth")] == pytest.approx([0.1, 0.2, 0.05])
    # the cylinders' axis (meshcat's y) is the object's z
    for name in ("pill", "can"):
        axis = (placed[f"{env}/{name}"] @ placed[f"{env}/{name}/cylinder"])[:3, 1]
        assert np.allclose(axis, [0, 0, 1])
    top = placed[f"{env}/pill"] @ placed[f"{env}/pill/end0"]
    assert np.allclose(top[:3, 3], [0.3, 0.2, -0.3])
    # the plane: its box's top face lies on n·x = offset, its normal along n, the solid side below
    wall = placed[f"{env}/wall"] @ placed[f"{env}/wall/plane"]
    box = geometry[f"{env}/wall/plane"]
    n = np.array([1.0, 0.0, 0.0])
    assert np.allclose(wall[:3, 2], n)
    assert float(n @ (wall[:3, 3] + 0.5 * box["depth"] * wall[:3, 2])) == pytest.approx(-0.2)
    assert box["depth"] <= 0.001 and box["width"] >= 2.0
    assert made[f"{env}/wall/plane"][-1]["object"]["materials"][0]["color"] == 0x334C66  # round(255 × (0.2, 0.3, 0.4))
    assert made[f"{env}/ball/sphere"][-1]["object"]["materials"][0]["transparent"]  # the default grey is translucent


def test_robot_is_placed_at_its_base():
    """A robot whose base is not the world frame is drawn there: its solid arm and ghosts hang from robot.base."""
    robot = _pendulum(WALL)
    robot.base = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 0.7), np.array([0.1, -0.2, 0.3]))
    with vsa_pin.Viewer(robot, quiet=True) as v:
        placed = {p: _matrix(cs[-1]) for p, cs in _by_path(_commands(v.vis.static_html()), "set_transform").items()}
    assert np.allclose(placed["vsa_pin/link"], robot.base.homogeneous)
    assert np.allclose(placed["vsa_pin/ghosts"], robot.base.homogeneous)


def test_draw_environment_follows_added_and_removed_objects():
    """Objects added or removed after the viewer started appear or vanish at the next display (draw_environment redraws them)."""
    robot = _pendulum()
    with vsa_pin.Viewer(robot, quiet=True) as v:
        def objects() -> set[str]:  # type: ignore[no-untyped-def]
            return {p for p in _by_path(_commands(v.vis.static_html()), "set_object") if p.startswith("vsa_pin/environment")}

        assert objects() == set()
        robot.environment.add(WALL)
        v.display([0.0])
        assert objects() == {"vsa_pin/environment/wall/plane"}
        robot.environment.remove("wall")
        robot.environment.add(name="ball", shape="sphere", radius=0.05, xyz=[0.3, 0, -0.4], stiffness=1e4)
        v.draw_environment()
        assert objects() == {"vsa_pin/environment/ball/sphere"}


def test_live_arrows_follow_the_contact_force():
    """display(forces=(points, forces)) draws an arrow from the contact point along the force, force_scale × |F| long and capped at max_arrow, hidden without contact; submit passes it to the drawing thread."""
    from vsa_pin.viewer import TIP_LENGTH

    robot = _pendulum(WALL)
    point = np.array([[-0.2, 0.0, -0.47]])
    with vsa_pin.Viewer(robot, quiet=True, force_scale=0.004, max_arrow=0.15) as v:
        def arrow() -> tuple[bool, Any, Any]:  # type: ignore[no-untyped-def]
            """Whether the wall's arrow is shown, and the placements of its shaft and tip (None before any)."""
            commands = _commands(v.vis.static_html())
            shown = [c["value"] for c in _by_path(commands, "set_property")["vsa_pin/contact/wall"] if c["property"] == "visible"]
            placed = {p: _matrix(cs[-1]) for p, cs in _by_path(commands, "set_transform").items()}
            return shown[-1], placed.get("vsa_pin/contact/wall/shaft"), placed.get("vsa_pin/contact/wall/tip")

        assert not arrow()[0]  # hidden until a contact is shown
        for magnitude, expected in ((20.0, 0.004 * 20.0), (50.0, 0.15)):  # 0.004 m/N × 50 N is past the cap
            direction = np.array([0.8, 0.0, 0.6])
            v.display([0.3], forces=(point, magnitude * direction[None, :]))
            shown, shaft, tip = arrow()
            assert shown
            assert np.allclose(shaft[:3, 1] / np.linalg.norm(shaft[:3, 1]), direction)
            length = np.linalg.norm(shaft[:3, 1]) + TIP_LENGTH
            assert length == pytest.approx(expected)
            assert np.allclose(shaft[:3, 3] - 0.5 * shaft[:3, 1], point[0])  # the shaft starts at the contact point
            assert np.allclose(tip[:3, 3], point[0] + (length - 0.5 * TIP_LENGTH) * direction)
        v.display([0.3], forces=(np.full((1, 3), np.nan), np.zeros((1, 3))))
        assert not arrow()[0]
        with pytest.raises(vsa_pin.VsaPinError, match=r"one row per environment object \(wall\)"):
            v.display([0.3], forces=(np.zeros((2, 3)), np.zeros((2, 3))))
        # what the simulation's live view hands over: the contact rows of the plant's state
        plant = vsa_pin.Plant(robot, 1e-3)
        with pytest.warns(vsa_pin.InitialContactWarning):
            plant.reset([0.45])  # the bob pressed into the wall
        f, p, _, _ = robot.engine.contact_rows(robot.contact_model(), plant.x[None, :])
        assert np.linalg.norm(f[0, 0]) > 0
        v.submit(plant.state.q, forces=(p[0], f[0]))
        v.flush()
        assert v.frames_drawn == 1 and v.errors == []
        assert arrow()[0]
    with pytest.raises(vsa_pin.VsaPinError, match="force_scale must be a positive number"):
        vsa_pin.Viewer(robot, quiet=True, force_scale=0.0)


def test_replay_has_the_objects_and_force_arrows(tmp_path):
    """A replay of a run with contact draws the objects and animates one arrow per object: shown while it touches, hidden otherwise, its longest force_scale × the largest |F|."""
    from vsa_pin.viewer import TIP_LENGTH

    robot = _pendulum(WALL, {"name": "far", "shape": "sphere", "radius": 0.05, "xyz": [2.0, 0, 0], "stiffness": 1e4})
    log = _swing(robot)
    html = tmp_path / "run.html"
    log.to_html(html, robot)
    commands = _commands(html.read_text())
    made = _by_path(commands, "set_object")
    assert {"vsa_pin/environment/wall/plane", "vsa_pin/environment/far/sphere"} <= set(made)
    assert {"vsa_pin/contact/wall/shaft", "vsa_pin/contact/wall/tip", "vsa_pin/contact/far/shaft"} <= set(made)
    tracks = _tracks(commands)
    shown = tracks[("vsa_pin/contact/wall", ".visible")]
    assert True in shown and False in shown and not shown[0] and not shown[-1]
    assert not any(path == "vsa_pin/contact/far" for path, _ in tracks)  # never touched: no track, stays hidden
    lengths = np.array(tracks[("vsa_pin/contact/wall/shaft", ".scale")])[:, 1]
    tips = np.array(tracks[("vsa_pin/contact/wall/tip", ".scale")])[:, 0]
    longest = float(np.max((lengths + TIP_LENGTH * tips)[np.array(shown)]))
    largest = float(np.linalg.norm(log.contact_force, axis=2).max())
    assert longest == pytest.approx(min(0.005 * largest, 0.5))
    plain = _commands(_swing(_pendulum()).to_html(tmp_path / "plain.html", _pendulum()).read_text())
    assert not any(c.get("path", "").startswith(("/meshcat/vsa_pin/environment/", "/meshcat/vsa_pin/contact/")) for c in plain)
    assert not any(p.startswith("vsa_pin/contact") for p, _ in _tracks(plain))


# ------------------------------------------------------------------ browser


def _red(img: np.ndarray) -> np.ndarray:
    """Pixels of the red force arrows."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 120) & (g < 0.45 * r) & (b < 0.45 * r)


def test_browser_replay_shows_the_wall_and_the_pressing_force(browser, tmp_path):
    """In Chromium, the offline replay of the pendulum pressed against a (dark) wall shows the wall and a red force arrow while it presses, and no arrow once the wall is gone."""
    from .browser import pixels

    robot = _pendulum({**WALL, "damping": 200.0, "color": [0.1, 0.1, 0.1, 1.0]})

    def frames(log: vsa_pin.SimLog) -> list[np.ndarray]:
        """Screenshots over the 1 s replay, once its scene has loaded, at set times of the run (the replay paused there, so
        a slow machine shows the same frames)."""
        path = tmp_path / "run.html"
        with vsa_pin.Viewer(robot, quiet=True, force_scale=0.02) as v:
            v.vis["/Axes"].set_property("visible", False)  # the world's x axis is red too
            v.record(log, path)
        page = browser.new_page(viewport={"width": 800, "height": 600})
        page.goto(path.as_uri())
        wait_for(page, lambda im: ((im[..., 0] > 180) & (im[..., 1] > 80) & (im[..., 1] < 170) & (im[..., 2] < 80)).sum() > 200)  # the orange bob
        page.evaluate("viewer.animator.pause()")
        shots = []
        for t in (0.2, 0.35, 0.5, 0.65, 0.8, 0.95):
            # seek, then wait two animation frames: the viewer has drawn that time when the second begins
            page.evaluate("t => new Promise(done => { viewer.animator.seek(t); requestAnimationFrame(() => requestAnimationFrame(done)); })", t)
            shots.append(pixels(page.screenshot()))
        page.close()
        return shots

    pressed = _swing(robot, duration=1.0, kp=60.0, q_des=0.8)
    touching = np.linalg.norm(pressed.contact_force[:, 0], axis=1) > 5.0
    assert touching[-1] and touching.mean() > 0.8  # pressed against the wall from 0.1 s on
    shots = frames(pressed)
    assert sum(_red(im).sum() > 100 for im in shots) >= 4, "no force arrow while the bob presses on the wall"
    assert all((im.max(axis=2) < 60).sum() > 50000 for im in shots), "no (dark) wall"
    robot.environment.clear()
    shots = frames(_swing(robot, duration=1.0, kp=60.0, q_des=0.8))
    assert all(_red(im).sum() < 50 for im in shots)
    assert all((im.max(axis=2) < 60).sum() < 50000 for im in shots)
