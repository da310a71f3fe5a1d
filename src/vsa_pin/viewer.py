"""Live 3D view in the browser (meshcat): the link pose, and ghosts of θ, q̄ and q_d.

Optional part: needs ``meshcat`` (``pip install meshcat``), imported only here. Meshes come
from the arm's URDF through Pinocchio's own loader (``package://`` and relative paths
resolved); the page is served by meshcat on localhost and loads nothing from outside.

* The solid robot is the link pose q; translucent ghosts in distinct colours show the
  motor pose θ (orange), q̄ (green) and the target q_d (blue). Each is a node of the
  meshcat scene tree, toggled from the page's control panel or with :meth:`Viewer.show`.
* :meth:`Viewer.submit` hands a state to a drawing thread that keeps only the newest one:
  a live view drops frames and never waits for the browser.
* :meth:`Viewer.record` turns a :class:`~vsa_pin.SimLog` into a self-contained HTML
  animation (``static_html``) that replays with no server and no network.
"""

from __future__ import annotations

import base64
import contextlib
import gzip
import io
import math
import re
import sys
import threading
import time
import weakref
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .exceptions import ViewerUnavailable, VsaPinError
from .meshes import ghost_geometry, light_geometry
from .robot import VectorLike, VSARobot

__all__ = ["GHOSTS", "Viewer", "ViewerUnavailable"]

GHOSTS: dict[str, tuple[float, float, float, float]] = {
    "theta": (1.0, 0.55, 0.0, 0.35),  # motor pose: orange
    "qbar": (0.1, 0.8, 0.2, 0.35),  # link-side equivalent: green
    "q_des": (0.2, 0.4, 1.0, 0.30),  # target: blue
}
"""Ghost name → RGBA colour."""

ROOT = "vsa_pin"
REPLAY_REPETITIONS = 1_000_000  # the replay loops (three.js keeps the last pose only while looping)


def _meshcat() -> Any:
    try:
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.transformations  # noqa: F401
        from pinocchio.visualize import MeshcatVisualizer
    except ImportError as e:
        raise ViewerUnavailable(f"the viewer needs meshcat ({e}): pip install meshcat") from None
    return meshcat, MeshcatVisualizer


class Viewer:
    """A meshcat view of a :class:`~vsa_pin.VSARobot` (see the module doc).

    Args:
        robot: The robot.
        zmq_url: A running meshcat server to connect to; default: start one on localhost.
        ghosts: Which ghosts to create (``"theta"``, ``"qbar"``, ``"q_des"``).
        fps: Largest live frame rate [Hz].
        quiet: Do not print the URL.
        frames: Frame triads to draw on the solid arm: True for the last frame (the tool),
            or frame names from the URDF.

    Attributes:
        url: The page to open in a browser.
    """

    def __init__(
        self,
        robot: VSARobot,
        zmq_url: str | None = None,
        ghosts: Iterable[str] = tuple(GHOSTS),
        fps: float = 30.0,
        quiet: bool = False,
        frames: bool | Iterable[str] = False,
    ) -> None:
        meshcat, Visualizer = _meshcat()
        ghosts = tuple(ghosts)
        for g in ghosts:
            if g not in GHOSTS:
                raise VsaPinError(f"unknown ghost '{g}'; ghosts are: {', '.join(GHOSTS)}")
        self.robot = robot
        self.fps = float(fps)
        frame_ids = self._frame_ids(frames)  # checked before any server starts
        d = robot.description
        if d.missing_packages:
            raise ViewerUnavailable(
                f"{d.urdf_path}: package {', '.join(repr(n) for n in d.missing_packages)} of its meshes not found "
                f"(looked in the spec's package_dirs, ROS_PACKAGE_PATH and every folder above the URDF); "
                "add package_dirs: [FOLDER] to the spec or set ROS_PACKAGE_PATH"
            )
        dirs = [str(p) for p in d.package_dirs]
        try:
            visual = pin.buildGeomFromUrdf(robot.model, str(d.urdf_path), pin.GeometryType.VISUAL, package_dirs=dirs)
        except Exception as e:  # Pinocchio/coal report missing meshes as ValueError or RuntimeError
            raise ViewerUnavailable(f"cannot load the visual meshes of {d.urdf_path}: {e}") from None
        try:  # ghosts use the simpler collision meshes, which take a colour (textured meshes keep their own)
            simple = pin.buildGeomFromUrdf(robot.model, str(d.urdf_path), pin.GeometryType.COLLISION, package_dirs=dirs)
        except Exception:
            simple = visual
        if simple.ngeoms == 0:
            simple = visual
        visual, simple = light_geometry(visual), ghost_geometry(simple)  # what the browser is sent
        self._server = None
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself; we do below
                self.vis = meshcat.Visualizer(zmq_url=zmq_url)
        except Exception as e:
            raise ViewerUnavailable(f"cannot start or reach a meshcat server ({e})") from None
        self._server = getattr(self.vis.window, "server_proc", None)
        # stop the server at exit even if close() is never called, without holding the viewer alive
        self._finalizer = weakref.finalize(self, _shut, self.vis.window, self._server)
        self.url: str = self.vis.url()
        if not quiet:
            print(f"vsa_pin viewer: open {self.url}", file=sys.stderr)
        self.vis[ROOT].delete()
        self._viz: dict[str, Any] = {}
        for name, color in [("link", None), *((g, GHOSTS[g]) for g in ghosts)]:
            geoms = visual if color is None else simple
            viz = Visualizer(robot.model, None, geoms.copy(), copy_models=False)  # no hidden collision copy of every mesh
            viz.initViewer(viewer=self.vis)
            node = f"{ROOT}/{name}" if name == "link" else f"{ROOT}/ghosts/{name}"
            viz.loadViewerModel(rootNodeName=node, visual_color=None if color is None else list(color))
            self._viz[name] = viz
        self._frame_camera()
        if frame_ids:
            self._viz["link"].displayFrames(True, frame_ids=frame_ids, axis_length=0.15, axis_width=3)
        self._latest: tuple[Any, ...] | None = None
        self._drawing = False  # the thread is drawing a state it took
        self._wake = threading.Condition()
        self._thread: threading.Thread | None = None
        self._stop = False
        self.frames_drawn = 0
        self.errors: list[str] = []

    # ------------------------------------------------------------------ scene
    def _frame_camera(self) -> None:
        """Frame the arm from above in a three-quarter view, the floor grid under its base sized to its reach.

        The camera looks at the base from 35° above the floor and 45° round from the x axis,
        at 1.9 × the reach (the farthest frame from the base at q = 0, at least 0.3 m); the
        grid (meshcat's, 20 m across) is scaled to 4 × the reach, so its lines stay visible
        and the arm stands on it.
        """
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, self.robot.configuration(np.zeros(self.robot.nq)))
        reach = max(0.3, max(float(np.linalg.norm(f.translation)) for f in data.oMf))
        distance, elevation, azimuth = 1.9 * reach, math.radians(35.0), math.radians(45.0)
        horizontal = distance * math.cos(elevation)
        cam = self.vis["/Cameras/default/rotated/<object>"]  # three.js frame: y up
        cam.set_property(
            "position",
            [horizontal * math.cos(azimuth), distance * math.sin(elevation), horizontal * math.sin(azimuth)],
        )
        scale = 4.0 * reach / 20.0
        self.vis["/Grid"].set_transform(np.diag([scale, scale, scale, 1.0]))

    def _frame_ids(self, frames: bool | Iterable[str]) -> list[int]:
        """Indices of the frames to draw triads for (True: the last frame, the tool)."""
        if not frames:
            return []
        names = [f.name for f in self.robot.model.frames]
        wanted = [names[-1]] if frames is True else list(frames)
        for name in wanted:
            if name not in names:
                raise VsaPinError(f"unknown frame '{name}'; frames are: {', '.join(names)}")
        return [names.index(n) for n in wanted]

    def show(self, name: str, visible: bool = True) -> None:
        """Show or hide ``"link"`` or a ghost (``"theta"``, ``"qbar"``, ``"q_des"``)."""
        if name not in self._viz:
            raise VsaPinError(f"unknown view '{name}'; views are: {', '.join(self._viz)}")
        path = f"{ROOT}/{name}" if name == "link" else f"{ROOT}/ghosts/{name}"
        self.vis[path].set_property("visible", bool(visible))

    def display(
        self,
        q: VectorLike,
        theta: VectorLike | None = None,
        qbar: VectorLike | None = None,
        q_des: VectorLike | None = None,
    ) -> None:
        """Draw one state: q as the solid arm, the others (joint-angle vectors [rad]) as ghosts."""
        r = self.robot
        self._viz["link"].display(r.configuration(r.vector(q)))
        for name, value in (("theta", theta), ("qbar", qbar), ("q_des", q_des)):
            if value is not None and name in self._viz and not np.isnan(np.asarray(value, dtype=float)).any():
                self._viz[name].display(r.configuration(r.vector(value, name)))

    # ------------------------------------------------------------------ live
    def submit(self, q: VectorLike, theta: Any = None, qbar: Any = None, q_des: Any = None) -> None:
        """Hand a state to the drawing thread; returns at once (older undrawn states are dropped)."""
        copy = [None if v is None else np.array(v, dtype=float) for v in (q, theta, qbar, q_des)]
        with self._wake:
            self._latest = tuple(copy)
            self._wake.notify()
        if self._thread is None:
            self._thread = threading.Thread(target=self._draw_loop, name="vsa_pin-viewer", daemon=True)
            self._thread.start()

    def _draw_loop(self) -> None:
        period = 1.0 / self.fps
        while True:
            with self._wake:
                while self._latest is None and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                state: tuple[Any, ...] = self._latest or ()
                self._latest = None
                self._drawing = True
            t0 = time.perf_counter()
            try:
                self.display(*state)
                self.frames_drawn += 1
            except Exception as e:  # a broken connection must not stop the simulation
                self.errors.append(str(e))
                return
            finally:
                self._drawing = False
            time.sleep(max(0.0, period - (time.perf_counter() - t0)))

    def flush(self, timeout: float = 5.0) -> None:
        """Wait until the drawing thread has drawn the last submitted state."""
        end = time.perf_counter() + timeout
        while (
            (self._latest is not None or self._drawing)
            and time.perf_counter() < end and self._thread is not None and self._thread.is_alive()
        ):
            time.sleep(0.005)

    # ------------------------------------------------------------------ recording
    def record(self, log: Any, path: str | Path | None = None, fps: float = 30.0) -> str:
        """A self-contained HTML animation of a run (q solid; θ, q̄, q_d as ghosts), written to ``path``.

        The page replays in a browser from a ``file://`` path, with no server and no network.
        """
        meshcat, _ = _meshcat()
        r = self.robot
        t = np.asarray(log.t) - float(log.t[0])
        frames = np.arange(0.0, t[-1] + 1e-9, 1.0 / fps) if len(t) > 1 else np.array([0.0])
        idx = np.minimum(np.searchsorted(t, frames), len(t) - 1)
        anim = meshcat.animation.Animation(default_framerate=fps)
        sources = {"link": log.q, "theta": log.theta, "qbar": log.qbar, "q_des": log.q_des}
        for f, i in enumerate(idx):
            with anim.at_frame(self.vis, f) as frame:
                for name, viz in self._viz.items():
                    x = np.asarray(sources[name][i], dtype=float)
                    if np.isnan(x).any():
                        continue
                    viz.viewer = frame  # Pinocchio's display, recorded into the animation frame
                    try:
                        viz.display(r.configuration(x))
                    finally:
                        viz.viewer = self.vis
        last = len(t) - 1  # the scene's own pose, for a browser that shows it before or after the clip
        self.display(log.q[last], theta=log.theta[last], qbar=log.qbar[last], q_des=log.q_des[last])
        self.vis.set_animation(anim, play=True, repetitions=REPLAY_REPETITIONS)
        html = _in_order(self.vis.static_html())
        if path is not None:
            Path(path).write_text(html, encoding="utf-8")
        return html

    # ------------------------------------------------------------------ life cycle
    def close(self) -> None:
        """Stop the drawing thread and the meshcat server this viewer started."""
        wake = getattr(self, "_wake", None)  # None when __init__ failed part-way
        if wake is not None:
            with wake:
                self._stop = True
                wake.notify_all()
        finalizer = getattr(self, "_finalizer", None)
        if finalizer is not None:
            finalizer()  # once: the socket, the server and its pipes
        self._server = None

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @classmethod
    def try_start(cls, robot: VSARobot, **kwargs: Any) -> Viewer | None:
        """A viewer, or None after printing why it cannot start (the simulation goes on without)."""
        try:
            return cls(robot, **kwargs)
        except VsaPinError as e:
            print(f"vsa_pin: no live view: {e}", file=sys.stderr)
            return None


def _shut(window: Any, server: Any) -> None:
    """Close a meshcat window's socket (its context is zmq's shared one), and kill its server, closing its pipes."""
    socket = getattr(window, "zmq_socket", None)
    if socket is not None:
        with contextlib.suppress(Exception):
            socket.close(linger=0)
    if server is None:
        return
    if server.poll() is None:
        server.kill()
        with contextlib.suppress(Exception):
            server.wait(timeout=5)
    for pipe in (server.stdin, server.stdout, server.stderr):
        if pipe is not None:
            pipe.close()


_FETCH = re.compile(
    r'fetch\("(data:application/octet-binary;base64,[^"]*)"\)\s*\.then\(res => res\.arrayBuffer\(\)\)\s*'
    r"\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);"
)
_KIND_ORDER = {b"set_object": 0, b"delete": 0, b"set_transform": 1, b"set_property": 1, b"set_animation": 2}


def _kind(url: str) -> bytes:
    head = base64.b64decode(url.split(",", 1)[1][:64] + "==="[: (-len(url.split(",", 1)[1][:64])) % 4])
    for kind in _KIND_ORDER:
        if kind in head:
            return kind
    return b""


def _gzipped(url: str) -> str:
    """The command of a ``data:`` URL, gzip-compressed where that makes it shorter (meshes, mostly:
    COLLADA text and vertex arrays shrink three to five times); the page inflates it again."""
    raw = base64.b64decode(url.split(",", 1)[1])
    packed = gzip.compress(raw, compresslevel=6, mtime=0)
    if len(packed) >= len(raw):
        return url
    return "data:application/gzip;base64," + base64.b64encode(packed).decode("ascii")


def _in_order(html: str) -> str:
    """meshcat's static page applies its commands in parallel fetches, the animation first; apply
    them one after the other instead: objects, then poses and properties, then the animation."""
    found = list(_FETCH.finditer(html))
    if not found:
        return html
    urls = sorted((m.group(1) for m in found), key=lambda u: _KIND_ORDER.get(_kind(u), 1))
    script = (
        "const vsaPinCommands = [\n" + ",\n".join(f'"{_gzipped(u)}"' for u in urls) + "];\n"
        "(async () => { for (const url of vsaPinCommands) {\n"
        "  const res = await fetch(url);\n"
        "  const body = url.startsWith('data:application/gzip') ? new Response(res.body.pipeThrough(new DecompressionStream('gzip'))) : res;\n"
        "  viewer.handle_command_bytearray(new Uint8Array(await body.arrayBuffer()));\n"
        "} })();\n"
    )
    return html[: found[0].start()] + script + html[found[-1].end() :]
