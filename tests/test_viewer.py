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
    img = wait_for(page, lambda im: colour_mask(im, "orange").sum() < 300)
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
    """5 replays in one process leave the count of open file descriptors flat (viewers close their socket, server and pipes)."""
    import gc
    import os

    from .helpers import pendulum

    robot = pendulum(20.0)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.1])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 5.0, 0.5, [0.1]), 0.02, 1000.0, progress=False)
    log.to_html(tmp_path / "r.html", robot)  # first use: imports and shared zmq context
    before = len(os.listdir("/proc/self/fd"))
    for _ in range(5):  # each replay starts and ends a meshcat server: one fd left open per replay shows as 5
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


# ------------------------------------------------------------------ ghosts that coincide, framing


def _visible_commands(html):  # type: ignore[no-untyped-def]
    """A page's last static "visible" value per path, and the paths with a "visible" animation track."""
    from .test_contact_view import _by_path, _commands, _tracks

    commands = _commands(html)
    static = {p: [c["value"] for c in cs if c["property"] == "visible"] for p, cs in _by_path(commands, "set_property").items()}
    tracks = {p for p, name in _tracks(commands) if name == ".visible"}
    return {p: v[-1] for p, v in static.items() if v}, tracks


def test_ghosts_that_coincide_with_the_arm_or_an_earlier_ghost_are_hidden(panda):
    """A ghost within `coincide` of the arm (or of a ghost shown before it), or without a pose, is hidden; one that stands apart is shown."""
    joint = np.eye(7)[1]
    with vsa_pin.Viewer(panda, quiet=True) as v:
        assert v.find_visible_ghosts(Q, {"theta": Q + 0.1 * joint, "qbar": Q, "q_des": Q}) == {"theta": True, "qbar": False, "q_des": False}
        assert v.find_visible_ghosts(Q, {"theta": Q + 1e-5 * joint, "qbar": Q + 0.05 * joint, "q_des": Q + 0.05 * joint}) == {
            "theta": False, "qbar": True, "q_des": False,  # q_d sits on q̄, not on the arm
        }
        assert v.find_visible_ghosts(Q, {"theta": None, "qbar": np.full(7, np.nan), "q_des": Q + 0.01 * joint}) == {
            "theta": False, "qbar": False, "q_des": True,
        }
        # 1e-5 rad at the shoulder moves the hand ~8 µm: under 1 mm, over 0
    with vsa_pin.Viewer(panda, quiet=True, coincide=0.0) as v:
        assert v.find_visible_ghosts(Q, {"theta": Q + 1e-5 * joint}) == {"theta": True}
    with pytest.raises(vsa_pin.VsaPinError, match=re.escape("coincide must be a distance ≥ 0 [m] (got -1.0)")):
        vsa_pin.Viewer(panda, quiet=True, coincide=-1.0)


def test_ghosts_are_hidden_until_given_and_follow_the_live_state(panda):
    """A new viewer's ghosts are hidden (their geometry is not placed yet); display shows a ghost apart from the arm and hides it again when it comes to coincide."""
    visuals = {g: f"vsa_pin/ghosts/{g}/visuals" for g in ("theta", "qbar", "q_des")}
    with vsa_pin.Viewer(panda, quiet=True) as v:
        shown, _ = _visible_commands(v.vis.static_html())
        assert [shown[visuals[g]] for g in visuals] == [False, False, False]
        v.display(Q, theta=Q + 0.1, qbar=Q + 0.1, q_des=Q)
        shown, _ = _visible_commands(v.vis.static_html())
        assert [shown[visuals[g]] for g in visuals] == [True, False, False]
        v.display(Q + 0.1)  # the ghosts keep their poses; now the arm is where θ and q̄ are, and q_d apart
        shown, _ = _visible_commands(v.vis.static_html())
        assert [shown[visuals[g]] for g in visuals] == [False, False, True]


def _resting_panda_log(panda):  # type: ignore[no-untyped-def]
    plant = vsa_pin.Plant(panda, 1e-3)
    plant.reset(Q)  # θ holds Q statically: q = q̄ = q_d, θ deflected by gravity
    return vsa_pin.simulate(plant, C.LinkSideController(panda, 20.0, 3.0, Q), 0.1, 1000.0, progress=False)


def test_replay_at_rest_hides_the_ghosts_on_the_arm(panda):
    """A replay of an arm at rest hides the q̄ and q_d ghosts (they coincide with the arm) and shows θ, with no visibility track for a ghost that never changes."""
    log = _resting_panda_log(panda)
    assert np.abs(log.qbar - log.q).max() < 1e-9 and np.abs(log.theta - log.q).max() > 0.05
    with vsa_pin.Viewer(panda, quiet=True) as v:
        shown, tracks = _visible_commands(v.record(log))
    assert shown["vsa_pin/ghosts/qbar/visuals"] is False and shown["vsa_pin/ghosts/q_des/visuals"] is False
    assert shown["vsa_pin/ghosts/theta/visuals"] is True
    assert not any("ghosts" in p for p in tracks)


def test_replay_ghost_visibility_follows_the_run(tmp_path):
    """In a replay, a ghost that leaves the arm and comes back gets a visibility track: shown while apart, hidden while on the arm."""
    from .helpers import pendulum

    robot = pendulum(20.0)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.0])
    ctrl = C.LinkSideController(robot, 5.0, 0.5, [0.0])
    log = vsa_pin.simulate(plant, ctrl, 0.3, 1000.0, events=[vsa_pin.TargetChange(0.1, [0.5])], progress=False)
    from .test_contact_view import _commands, _tracks

    with vsa_pin.Viewer(robot, quiet=True) as v:
        tracks = _tracks(_commands(v.record(log)))
    shown = tracks[("vsa_pin/ghosts/q_des/visuals", ".visible")]
    assert shown[0] is False and True in shown  # q_d on the arm at first, apart once the target jumps


def test_camera_frames_tall_robots():
    """The camera's view holds every corner of a tall arm's bounding box (finger_edu, double_pendulum): the scene is shifted to centre the box and the camera stands back until it fits 75°."""
    from .test_contact_view import _by_path, _commands, _matrix

    for name in ("finger_edu", "double_pendulum"):
        robot = vsa_pin.VSARobot.from_dict({
            "urdf": f"example-robot-data:{name}",
            "defaults": {"motor_inertia": 0.05, "max_deflection": 0.3, "spring": {"type": "linear", "stiffness": 200.0}},
        })
        with vsa_pin.Viewer(robot, quiet=True) as v:
            commands = _commands(v.vis.static_html())
            lo, hi = v._box([robot.default_pose()])
        shift = _matrix(_by_path(commands, "set_transform")["/meshcat"][-1])
        camera = [c for c in _by_path(commands, "set_property")["/Cameras/default/rotated/<object>"] if c["property"] == "position"][-1]
        x, y, z = camera["value"]
        eye = np.array([x, -z, y])  # three.js (y up) → world (z up), relative to the orbit centre
        target = -shift[:3, 3]
        assert np.allclose(target, 0.5 * (lo + hi))
        assert hi[2] - lo[2] > 0.3  # tall
        look = -eye / np.linalg.norm(eye)
        right = np.cross(look, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, look)
        for corner in np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T:
            ray = corner - (target + eye)
            across = np.degrees(np.arctan2(np.abs([ray @ up, ray @ right]), ray @ look))
            assert np.all(across < 37.5), (name, corner, across)  # half of 75°, up and across (a landscape page is wider)


def test_browser_shows_a_tall_robot_whole(browser):
    """In Chromium the whole of finger_edu is in view: the pixels the arm covers (it hidden against it shown) keep clear of the page's edges."""
    from .browser import pixels

    robot = vsa_pin.VSARobot.from_dict({
        "urdf": "example-robot-data:finger_edu",
        "defaults": {"motor_inertia": 0.05, "max_deflection": 0.3, "spring": {"type": "linear", "stiffness": 200.0}},
    })
    with vsa_pin.Viewer(robot, quiet=True) as v:
        v.display(robot.default_pose())
        page = browser.new_page(viewport={"width": 800, "height": 600})
        page.goto(v.url)
        wait_for(page, lambda im: robot_mask(im)[100:500, 200:600].sum() > 3000)
        page.wait_for_function("() => viewer.camera.position.x !== 3")  # the framing has arrived (meshcat's default is (3, 1, 0))
        shown = pixels(page.screenshot())
        v.show("link", False)
        hidden = wait_for(page, lambda im: (np.abs(im - shown).max(axis=2) > 40).sum() > 3000)
        page.close()
    arm = np.abs(hidden - shown).max(axis=2) > 40
    rows, cols = np.nonzero(arm)
    assert arm.sum() > 3000
    assert rows.min() > 5 and rows.max() < 594 and cols.min() > 5 and cols.max() < 794, (rows.min(), rows.max(), cols.min(), cols.max())
    assert rows.max() - rows.min() > 250  # and it fills the view: over 40 % of its height


def _green(img):  # type: ignore[no-untyped-def]
    """Pixels tinted green by the q̄ ghost."""
    return colour_mask(img, "green")


def test_browser_replay_at_rest_does_not_speckle(panda, browser, tmp_path):
    """In Chromium the replay of an arm at rest shows no q̄ (green) ghost fighting the arm; with coincide=0 (only exact copies hidden) it does."""
    log = _resting_panda_log(panda)

    def shot(coincide: float):  # type: ignore[no-untyped-def]
        path = tmp_path / f"rest{coincide}.html"
        with vsa_pin.Viewer(panda, quiet=True, coincide=coincide) as v:
            v.record(log, path)
        page = browser.new_page(viewport={"width": 800, "height": 600})
        page.goto(path.as_uri())
        page.wait_for_function("() => viewer.camera.position.x !== 3", timeout=300_000)
        img = wait_for(page, lambda im: robot_mask(im)[100:450, 200:600].sum() > 3000 and colour_mask(im, "orange").sum() > 3000)
        page.close()
        return img

    fighting, clean = shot(0.0), shot(1e-3)
    assert _green(fighting)[100:450, 200:600].sum() > 300, "the defect is not reproduced: no green speckle at coincide=0"
    assert _green(clean)[100:450, 200:600].sum() < 30
    assert colour_mask(clean, "orange").sum() > 3000  # θ, deflected by gravity, stays shown


def test_viewer_and_replay_show_inline_in_a_notebook(tmp_path):
    """A Viewer renders as an iframe of its live page; the file to_html returns is a Path that renders the replay embedded (srcdoc)."""
    from pathlib import Path

    from vsa_pin.viewer import ReplayFile

    from .helpers import pendulum

    robot = pendulum(20.0)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.1])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 5.0, 0.5, [0.1]), 0.02, 1000.0, progress=False)
    with vsa_pin.Viewer(robot, quiet=True) as v:
        assert f'<iframe src="{v.url}"' in v._repr_html_()
    replay = log.to_html(tmp_path / "r.html", robot)
    assert isinstance(replay, ReplayFile) and isinstance(replay, Path) and replay == tmp_path / "r.html"
    page = replay._repr_html_()
    assert page.count('<iframe srcdoc="') == 1 and "&lt;html" in page.lower() and "<html" not in page.lower()


def test_a_replay_with_motor_pairs_draws_the_motor_ghost_at_the_pairs_mean(tmp_path):
    """A log of a pair-driven arm (4 motors, 2 joints) replays; the motor ghost stands at the pairs' mean (θ_a + θ_b)/2."""
    robot = vsa_pin.load_robot("qbmove_arm2", native=False)
    plant = vsa_pin.Plant(robot, 1e-3)
    plant.reset([0.3, 0.2])
    log = vsa_pin.simulate(plant, C.LinkSideController(robot, 20.0, 0.5, [0.3, 0.2]), 0.02, 1000.0, progress=False)
    viewer = vsa_pin.Viewer(robot, quiet=True)
    try:
        viewer.display(log.q[-1], theta=log.theta[-1])
        mean = 0.5 * (log.theta[-1][[0, 2]] + log.theta[-1][[1, 3]])
        np.testing.assert_allclose(viewer._ghost_q["theta"], mean, rtol=0, atol=1e-15)
    finally:
        viewer.close()
    log.to_html(tmp_path / "pair.html", robot)
    assert (tmp_path / "pair.html").stat().st_size > 10_000
