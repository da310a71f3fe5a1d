"""The meshcat viewer in a real (headless) browser: the arm, its ghosts, the offline replay."""

from __future__ import annotations

import re

import numpy as np
import pytest

import vsa_pin
from vsa_pin import controllers as C

from .browser import (
    colour_mask,
    robot_mask,
    wait_for,
)

Q = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])


@pytest.fixture
def viewer(panda):
    v = vsa_pin.Viewer(panda, quiet=True)
    yield v
    v.close()


def test_viewer_url_and_display(viewer):
    """The viewer serves on localhost and draws a state given as joint-angle vectors."""
    assert re.match(r"http://(127\.0\.0\.1|localhost):\d+/static/", viewer.url)
    viewer.display(Q, theta=Q + 0.1, qbar=Q, q_des=Q)
    with pytest.raises(vsa_pin.VsaPinError, match="views are: link, theta, qbar, q_des"):
        viewer.show("motor")


def test_frame_triads(panda):
    """Frame triads can be drawn for the tool frame or named frames; unknown names list the frames."""
    with vsa_pin.Viewer(panda, quiet=True, frames=["panda_link8", "panda_hand"]) as v:
        v.display(Q)
    with pytest.raises(vsa_pin.VsaPinError, match="unknown frame 'tool0'; frames are: universe"):
        vsa_pin.Viewer(panda, quiet=True, frames=["tool0"])


def test_browser_draws_the_arm_and_its_ghosts(viewer, browser):
    """In Chromium the solid arm is drawn, the ghost colours appear, nothing loads from outside localhost, and hiding the ghosts removes them."""
    viewer.display(Q, theta=Q + np.array([0.6, 0, 0, 0, 0, 0, 0]), qbar=Q - np.array([0.6, 0, 0, 0, 0, 0, 0]))
    page = browser.new_page(viewport={"width": 800, "height": 600})
    outside = []
    page.on("request", lambda req: None if req.url.startswith(("http://127.0.0.1", "http://localhost", "ws://127.0.0.1", "data:", "blob:")) else outside.append(req.url))
    page.goto(viewer.url)
    img = wait_for(  # the ghosts' simple meshes may show before the arm's textured ones have loaded
        page,
        lambda im: colour_mask(im, "orange").sum() > 1000 and colour_mask(im, "green").sum() > 1000
        and robot_mask(im)[150:500, 200:600].sum() > 2000,
    )
    assert outside == [], f"the page loaded from outside localhost: {outside}"
    middle = robot_mask(img)[150:500, 200:600]
    assert middle.sum() > 2000, "the solid arm is not drawn"
    assert colour_mask(img, "orange").sum() > 1000, "no θ ghost (orange)"
    assert colour_mask(img, "green").sum() > 1000, "no q̄ ghost (green)"
    for name in ("theta", "qbar", "q_des"):
        viewer.show(name, False)
    # what stays of these colours is the thin x (red) and y (green) lines of the origin's axes
    img = wait_for(page, lambda im: colour_mask(im, "orange").sum() < 300, timeout=20)
    assert colour_mask(img, "orange").sum() < 300 and colour_mask(img, "green").sum() < 300
    assert robot_mask(img)[150:500, 200:600].sum() > 2000
    page.close()


def test_offline_replay_opens_without_network(panda, browser, tmp_path):
    """The HTML replay of a run is self-contained: opened from file:// with all network refused, it draws the arm."""
    plant = vsa_pin.Plant(panda, 1e-3)
    plant.reset(Q)
    log = vsa_pin.simulate(plant, C.LinkSideController(panda, 20.0, 3.0, Q), 0.2, 1000.0,
                           [vsa_pin.Impulse(0.0, 0.1, np.full(7, 3.0))], progress=False)
    html = tmp_path / "run.html"
    log.to_html(html, panda)
    text = html.read_text()
    assert not re.search(r"""<(script|link)[^>]+(src|href)=["']https?://""", text)
    page = browser.new_page(viewport={"width": 800, "height": 600})
    requested = []

    def guard(route):  # type: ignore[no-untyped-def]
        url = route.request.url
        if url.startswith(("file:", "data:", "blob:")):
            route.continue_()
        else:
            requested.append(url)
            route.abort()

    page.route("**/*", guard)
    page.goto(html.as_uri())

    def drawn(im):  # type: ignore[no-untyped-def]
        box = (slice(150, 500), slice(200, 600))
        return robot_mask(im)[box].sum() + colour_mask(im, "orange")[box].sum() + colour_mask(im, "green")[box].sum()

    img = wait_for(page, lambda im: drawn(im) > 3000 and colour_mask(im, "orange").sum() > 1000)
    assert drawn(img) > 3000, "the replay does not draw the arm"
    assert colour_mask(img, "orange").sum() > 1000, "no θ ghost in the replay"
    assert requested == []
    page.close()


def test_live_view_during_simulation(panda, viewer):
    """simulate(viewer=...) draws frames while it runs, dropping frames instead of waiting."""
    plant = vsa_pin.Plant(panda, 1 / 3330)
    plant.reset(Q)
    log = vsa_pin.simulate(plant, C.LinkSideController(panda, 20.0, 3.0, Q), 0.3, viewer=viewer, progress=False)
    viewer.flush()
    assert viewer.frames_drawn >= 1 and viewer.errors == []
    assert viewer.frames_drawn < len(log.t)  # dropped frames: the view never set the pace


def test_no_viewer_means_a_message_not_a_failure(panda, monkeypatch, capsys):
    """When the viewer cannot start, try_start says why and returns None; simulation runs on."""
    import vsa_pin.viewer as V

    def broken():  # type: ignore[no-untyped-def]
        raise V.ViewerUnavailable("the viewer needs meshcat (test): pip install meshcat")

    monkeypatch.setattr(V, "_meshcat", broken)
    assert V.Viewer.try_start(panda) is None
    assert "no live view: the viewer needs meshcat (test): pip install meshcat" in capsys.readouterr().err
    plant = vsa_pin.Plant(panda, 1e-3)
    plant.reset(Q)
    vsa_pin.simulate(plant, C.LinkSideController(panda, 20.0, 3.0, Q), 0.01, 1000.0, viewer=None, progress=False)


def _replay(robot, q, tmp_path, duration=4.0):  # type: ignore[no-untyped-def]
    plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore")
    plant.reset(q)
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 50.0, 2.0, q), duration, progress=False)
    path = tmp_path / "replay.html"
    log.to_html(path, robot)
    return path.read_text()


def test_replay_sizes(panda, tmp_path):
    """A 4 s Panda replay is ≤ 16 MB and the asr_twodof arm's (27 MB of COLLADA meshes) ≤ 20 MB."""
    assert len(_replay(panda, Q, tmp_path)) <= 16e6
    asr = vsa_pin.VSARobot.from_dict({
        "urdf": "example-robot-data:asr_twodof",
        "defaults": {"motor_inertia": 0.05, "max_deflection": 0.3, "spring": {"type": "linear", "stiffness": 200.0}},
    })
    assert len(_replay(asr, np.zeros(asr.nq), tmp_path)) <= 20e6


def test_each_mesh_is_sent_once_per_view(panda):
    """The viewer sends one object per geometry per view (no hidden collision copies); ghosts are convex hulls."""
    import pinocchio as pin

    from vsa_pin.meshes import ghost_geometry

    with vsa_pin.Viewer(panda, quiet=True) as v:
        counts = {name: len(viz.visual_model.geometryObjects) for name, viz in v._viz.items()}
        assert all(viz.collision_model is None for viz in v._viz.values())
    d = panda.description
    collision = pin.buildGeomFromUrdf(panda.model, str(d.urdf_path), pin.GeometryType.COLLISION, package_dirs=[str(p) for p in d.package_dirs])
    assert counts["theta"] == collision.ngeoms
    hulls = ghost_geometry(collision)
    assert all(o.meshPath == "" for o in hulls.geometryObjects if o.geometry.__class__.__name__.startswith("BVH"))


def test_replays_leave_no_open_files(tmp_path):
    """100 replays in one process leave the count of open file descriptors flat (viewers close their socket, server and pipes)."""
    import gc
    import os

    from .helpers import pendulum

    robot = pendulum(20.0)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.1])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 5.0, 0.5, [0.1]), 0.02, 1000.0, progress=False)
    log.to_html(tmp_path / "r.html", robot)  # first use: imports and shared zmq context
    before = len(os.listdir("/proc/self/fd"))
    for _ in range(100):
        log.to_html(tmp_path / "r.html", robot)
    gc.collect()
    assert len(os.listdir("/proc/self/fd")) <= before


def test_replay_of_another_robot_is_refused(panda, tmp_path):
    """A log replayed with a robot whose joints are not the log's is refused, naming both."""
    from .helpers import pendulum

    robot = pendulum(20.0)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.1])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 5.0, 0.5, [0.1]), 0.01, 1000.0, progress=False)
    with pytest.raises(vsa_pin.VsaPinError, match=r"to_html: the robot's joints \(panda_joint1, .*\) are not the log's \(hinge\)"):
        log.to_html(tmp_path / "r.html", panda)
