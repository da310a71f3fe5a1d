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
* The objects of ``robot.environment`` are drawn in the world frame under
  ``vsa_pin/environment/<name>`` (:meth:`Viewer.draw_environment`), the robot at its
  ``robot.base``. Contact forces are red arrows under ``vsa_pin/contact/<name>``: from the
  contact point along the force the object exerts on the arm, ``force_scale`` [m/N] long
  (at most ``max_arrow`` [m]), hidden where there is no contact; live through
  ``forces=(points, forces)`` of :meth:`Viewer.display` / :meth:`Viewer.submit`, and in
  replays from the log's ``contact_point`` and ``contact_force``.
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

from .exceptions import ContactObjectError, ViewerUnavailable, VsaPinError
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
ENVIRONMENT = f"{ROOT}/environment"  # one node per environment object
CONTACT = f"{ROOT}/contact"  # one force arrow per environment object
OBJECT_COLOR = (0.6, 0.6, 0.6, 0.5)
"""RGBA of an environment object without a ``color``: a translucent grey."""
ARROW_COLOR = (0.9, 0.1, 0.1, 1.0)
"""RGBA of the contact-force arrows: red."""
PLANE_THICKNESS = 0.001  # a plane is drawn as a thin box [m], its top face on the plane
MIN_PLANE_SIZE = 2.0  # edge of a plane's box [m]: at least this, and 4 × the arm's reach
ARROW_RADIUS = 0.004  # shaft [m]
TIP_RADIUS = 0.012  # cone at the arrow's end [m]
TIP_LENGTH = 0.03  # [m]; an arrow shorter than this is its cone alone, shrunk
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
        force_scale: Length of a contact-force arrow per newton [m/N].
        max_arrow: Longest contact-force arrow [m] (larger forces are drawn this long).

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
        force_scale: float = 0.005,
        max_arrow: float = 0.5,
    ) -> None:
        meshcat, Visualizer = _meshcat()
        ghosts = tuple(ghosts)
        for g in ghosts:
            if g not in GHOSTS:
                raise VsaPinError(f"unknown ghost '{g}'; ghosts are: {', '.join(GHOSTS)}")
        for key, value in (("force_scale", force_scale), ("max_arrow", max_arrow)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise VsaPinError(f"{key} must be a positive number (got {value!r})")
        self.robot = robot
        self.fps = float(fps)
        self.force_scale = float(force_scale)
        self.max_arrow = float(max_arrow)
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
        base = robot.base.homogeneous  # the arm's frames are in its base frame: place its root in the world
        for node in (f"{ROOT}/link", f"{ROOT}/ghosts"):
            self.vis[node].set_transform(base)
        self._frame_camera()
        if frame_ids:
            self._viz["link"].displayFrames(True, frame_ids=frame_ids, axis_length=0.15, axis_width=3)
        self._arrows: dict[str, bool] = {}  # arrow node → shown
        self._environment_key: tuple[int, int] | None = None
        self.draw_environment()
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
        reach = self._reach()
        distance, elevation, azimuth = 1.9 * reach, math.radians(35.0), math.radians(45.0)
        horizontal = distance * math.cos(elevation)
        cam = self.vis["/Cameras/default/rotated/<object>"]  # three.js frame: y up
        cam.set_property(
            "position",
            [horizontal * math.cos(azimuth), distance * math.sin(elevation), horizontal * math.sin(azimuth)],
        )
        scale = 4.0 * reach / 20.0
        self.vis["/Grid"].set_transform(np.diag([scale, scale, scale, 1.0]))

    def _reach(self) -> float:
        """The farthest frame from the base at q = 0 [m], at least 0.3 m."""
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, self.robot.configuration(np.zeros(self.robot.nq)))
        return max(0.3, max(float(np.linalg.norm(f.translation)) for f in data.oMf))

    # ------------------------------------------------------------------ environment
    def draw_environment(self) -> None:
        """Draw the objects of ``robot.environment`` anew, each with its (hidden) force arrow.

        Called at construction; :meth:`display` calls it again when objects were added or
        removed since. Each object is a node ``vsa_pin/environment/<name>`` placed at its
        pose in the world, in its ``color`` or a translucent grey.
        """
        env = self.robot.environment
        self.vis[ENVIRONMENT].delete()
        self.vis[CONTACT].delete()
        self._arrows = {}
        for obj in env:
            self._draw_object(obj)
            self._arrow(obj.name)
        self._environment_key = (id(env), env.version)

    def _sync_environment(self) -> None:
        """Redraw the objects if the robot's environment changed since they were drawn."""
        env = self.robot.environment
        if (id(env), env.version) != self._environment_key:
            self.draw_environment()

    def _draw_object(self, obj: Any) -> None:
        """One environment object (a :class:`~vsa_pin.ContactObject`) as meshcat geometry."""
        meshcat, _ = _meshcat()
        g = meshcat.geometry
        path = f"{ENVIRONMENT}/{_node(obj.name)}"
        material = _material(obj.color or OBJECT_COLOR)
        pose = obj.pose.homogeneous
        eye = np.eye(4)
        parts: list[tuple[str, Any, np.ndarray]]  # (node, geometry, placement in the object's frame)
        if obj.shape == "plane":
            n = np.asarray(obj.normal, dtype=float)
            at = np.asarray(self.robot.base.translation, dtype=float)  # the box is centred under the arm's base
            pose = _placement(_along(n, 2), at - (float(n @ at) - float(obj.offset)) * n)
            size = max(MIN_PLANE_SIZE, 4.0 * self._reach())
            parts = [("plane", g.Box([size, size, PLANE_THICKNESS]), _placement(np.eye(3), [0.0, 0.0, -0.5 * PLANE_THICKNESS]))]
        elif obj.shape == "box":
            parts = [("box", g.Box(list(obj.size)), eye)]
        elif obj.shape == "sphere":
            parts = [("sphere", g.Sphere(obj.radius), eye)]
        elif obj.shape in ("cylinder", "capsule"):  # meshcat's cylinder axis is its y: turned onto our z
            parts = [("cylinder", g.Cylinder(obj.length, obj.radius), _placement(_Y_TO_Z, np.zeros(3)))]
            if obj.shape == "capsule":
                parts += [
                    (f"end{k}", g.Sphere(obj.radius), _placement(np.eye(3), [0.0, 0.0, sign * 0.5 * obj.length]))
                    for k, sign in enumerate((1.0, -1.0))
                ]
        else:
            parts = [("mesh", _mesh_geometry(obj, g), np.diag([*obj.scale, 1.0]))]
        self.vis[path].set_transform(pose)
        for node, geometry, local in parts:
            self.vis[f"{path}/{node}"].set_object(geometry, material)
            self.vis[f"{path}/{node}"].set_transform(local)

    def _arrow(self, name: str) -> str:
        """The node of the force arrow of object ``name`` (made, hidden, on first use)."""
        path = f"{CONTACT}/{_node(name)}"
        if path not in self._arrows:
            meshcat, _ = _meshcat()
            g = meshcat.geometry
            material = _material(ARROW_COLOR)
            self.vis[f"{path}/shaft"].set_object(g.Cylinder(1.0, ARROW_RADIUS), material)
            self.vis[f"{path}/tip"].set_object(g.Cylinder(TIP_LENGTH, radiusTop=0.0, radiusBottom=TIP_RADIUS), material)
            self.vis[path].set_property("visible", False)
            self._arrows[path] = False
        return path

    def _arrow_pose(self, point: Any, force: Any) -> tuple[np.ndarray, float, np.ndarray, float] | None:
        """Where an arrow for ``force`` [N] at ``point`` [m] goes: the shaft's rigid placement and
        length [m], the cone's rigid placement and scale; None where there is no contact."""
        p, f = np.asarray(point, dtype=float), np.asarray(force, dtype=float)
        magnitude = float(np.linalg.norm(f))
        if not (np.isfinite(p).all() and math.isfinite(magnitude)) or magnitude <= 0.0:
            return None
        total = min(self.force_scale * magnitude, self.max_arrow)
        shrink = min(1.0, total / TIP_LENGTH)
        tip = TIP_LENGTH * shrink
        shaft = max(total - tip, 1e-6)
        rotation = _along(f / magnitude, 1)
        d = rotation[:, 1]
        return _placement(rotation, p + 0.5 * shaft * d), shaft, _placement(rotation, p + (shaft + 0.5 * tip) * d), shrink

    def _show_forces(self, names: Iterable[str], points: Any, forces: Any) -> None:
        """Draw each named object's arrow for its contact point [m] and force [N] (world frame)."""
        names = list(names)
        points, forces = np.asarray(points, dtype=float), np.asarray(forces, dtype=float)
        if points.shape != (len(names), 3) or forces.shape != (len(names), 3):
            raise VsaPinError(
                f"forces: expected (points, forces) of shape ({len(names)}, 3) each, one row per environment object "
                f"({', '.join(names) or 'none'}); got {points.shape} and {forces.shape}"
            )
        for name, p, f in zip(names, points, forces):
            path = self._arrow(name)
            pose = self._arrow_pose(p, f)
            if pose is not None:
                shaft, length, tip, shrink = pose
                self.vis[f"{path}/shaft"].set_transform(shaft @ np.diag([1.0, length, 1.0, 1.0]))
                self.vis[f"{path}/tip"].set_transform(tip @ np.diag([shrink, shrink, shrink, 1.0]))
            if (pose is not None) != self._arrows[path]:  # a property only when it changes (the server keeps each)
                self.vis[path].set_property("visible", pose is not None)
                self._arrows[path] = pose is not None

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
        forces: tuple[Any, Any] | None = None,
    ) -> None:
        """Draw one state: q as the solid arm, the others (joint-angle vectors [rad]) as ghosts.

        ``forces`` is ``(points, forces)``: per object of ``robot.environment`` (in its order,
        that of ``contact_objects``) the contact point [m] and the force it exerts on the arm
        [N], both (objects, 3) in the world frame; an arrow is hidden where its point is NaN or
        its force zero. Without ``forces`` the arrows stay as they were.
        """
        r = self.robot
        self._sync_environment()
        self._viz["link"].display(r.configuration(r.vector(q)))
        for name, value in (("theta", theta), ("qbar", qbar), ("q_des", q_des)):
            if value is not None and name in self._viz and not np.isnan(np.asarray(value, dtype=float)).any():
                self._viz[name].display(r.configuration(r.vector(value, name)))
        if forces is not None:
            self._show_forces(r.environment.names, *forces)

    # ------------------------------------------------------------------ live
    def submit(
        self, q: VectorLike, theta: Any = None, qbar: Any = None, q_des: Any = None, forces: tuple[Any, Any] | None = None
    ) -> None:
        """Hand a state to the drawing thread; returns at once (older undrawn states are dropped).

        ``forces``: the contact points [m] and forces [N] per environment object, as for :meth:`display`.
        """
        copy: list[Any] = [None if v is None else np.array(v, dtype=float) for v in (q, theta, qbar, q_des)]
        copy.append(None if forces is None else tuple(np.array(v, dtype=float) for v in forces))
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
        A run with environment objects (``log.contact_force.shape[1] > 0``) shows each
        object's contact force as an arrow, hidden while it does not touch. Each frame shows
        the sample nearest its time, or, where the arm touches within the frame's period, the
        sample of the largest total contact force then (a short impact is not skipped).
        """
        meshcat, _ = _meshcat()
        r = self.robot
        t = np.asarray(log.t) - float(log.t[0])
        frames = np.arange(0.0, t[-1] + 1e-9, 1.0 / fps) if len(t) > 1 else np.array([0.0])
        idx = np.minimum(np.searchsorted(t, frames), len(t) - 1)
        self._sync_environment()
        touch = _contact_arrays(log, r.environment.names)
        if touch is not None:
            names, points, forces = touch
            total = np.linalg.norm(forces, axis=2).sum(axis=1)
            lo, hi = np.searchsorted(t, frames - 0.5 / fps), np.searchsorted(t, frames + 0.5 / fps)
            for f, (a, b) in enumerate(zip(lo, hi)):
                if b > a and total[a:b].max() > 0.0:
                    idx[f] = a + int(np.argmax(total[a:b]))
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
        if touch is not None:
            self._record_forces(anim, idx, *touch)
        last = len(t) - 1  # the scene's own pose, for a browser that shows it before or after the clip
        self.display(log.q[last], theta=log.theta[last], qbar=log.qbar[last], q_des=log.q_des[last])
        if touch is not None:
            self._show_forces(touch[0], touch[1][last], touch[2][last])
        self.vis.set_animation(anim, play=True, repetitions=REPLAY_REPETITIONS)
        html = _in_order(self.vis.static_html())
        if path is not None:
            Path(path).write_text(html, encoding="utf-8")
        return html

    def _record_forces(self, anim: Any, idx: np.ndarray, names: list[str], points: np.ndarray, forces: np.ndarray) -> None:
        """Animation tracks of the force arrows: per frame (samples ``idx``) shown or hidden, and where.

        An object that never touches gets no track (its arrow stays hidden); a hidden frame
        keeps the nearest shown pose, so that no arrow slides in from elsewhere.
        """
        for j, name in enumerate(names):
            path = self._arrow(name)
            poses = [self._arrow_pose(points[i, j], forces[i, j]) for i in idx]
            shown = [k for k, p in enumerate(poses) if p is not None]
            if not shown:
                continue
            held = poses[shown[0]]
            for f, pose in enumerate(poses):
                held = pose if pose is not None else held
                shaft, length, tip, shrink = held  # type: ignore[misc]  # poses[shown[0]] is not None
                with anim.at_frame(self.vis, f) as frame:
                    frame[path].set_property("visible", "boolean", pose is not None)
                    frame[f"{path}/shaft"].set_transform(shaft)
                    frame[f"{path}/shaft"].set_property("scale", "vector3", [1.0, length, 1.0])
                    frame[f"{path}/tip"].set_transform(tip)
                    frame[f"{path}/tip"].set_property("scale", "vector3", [shrink, shrink, shrink])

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


_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # Rx(90°): meshcat's y axis onto z


def _node(name: str) -> str:
    """An object's name as one meshcat path element."""
    return name.replace("/", "_")


def _placement(rotation: Any, translation: Any) -> np.ndarray:
    """The 4 × 4 homogeneous matrix of a rotation and a translation [m]."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def _along(direction: np.ndarray, axis: int) -> np.ndarray:
    """A rotation whose column ``axis`` (0: x, 1: y, 2: z) is the unit vector ``direction``."""
    d = direction / np.linalg.norm(direction)
    a = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = a - (a @ d) * d
    u /= np.linalg.norm(u)
    w = np.cross(u, d)  # (u, d, w) is right-handed, and so are its cyclic shifts
    columns = {0: (d, w, u), 1: (u, d, w), 2: (w, u, d)}[axis]
    return np.column_stack(columns)


def _material(rgba: Iterable[float]) -> Any:
    """A meshcat Phong material of an RGBA colour in [0, 1] (translucent where alpha < 1)."""
    meshcat, _ = _meshcat()
    r, g, b, a = (float(v) for v in rgba)
    color = (int(round(255 * r)) << 16) + (int(round(255 * g)) << 8) + int(round(255 * b))
    return meshcat.geometry.MeshPhongMaterial(color=color, opacity=a, transparent=a < 1.0)


def _mesh_geometry(obj: Any, g: Any) -> Any:
    """The meshcat geometry of a mesh object's file (STL, OBJ, COLLADA as they are; other formats through trimesh)."""
    path = Path(obj.file)
    loaders = {".stl": g.StlMeshGeometry, ".obj": g.ObjMeshGeometry, ".dae": g.DaeMeshGeometry}
    try:
        loader = loaders.get(path.suffix.lower())
        if loader is not None:
            return loader.from_file(str(path))
        import trimesh

        mesh: Any = trimesh.load(str(path), force="mesh", process=False)
        return g.TriangularMeshGeometry(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.uint32))
    except Exception as e:  # unreadable files raise many kinds
        raise ContactObjectError(f"cannot read mesh file '{path}' for the viewer ({e})", name=obj.name, key="file") from None


def _contact_arrays(log: Any, fallback: Iterable[str]) -> tuple[list[str], np.ndarray, np.ndarray] | None:
    """A log's object names, contact points [m] and forces [N] (samples, objects, 3); None without objects.

    Names come from ``meta["contact_objects"]``, else ``fallback`` (the environment's) when
    the counts agree, else ``object 0``, ``object 1``, ...
    """
    forces = getattr(log, "contact_force", None)
    if forces is None or np.ndim(forces) != 3 or np.shape(forces)[1] == 0:
        return None
    forces = np.asarray(forces, dtype=float)
    k = forces.shape[1]
    points = getattr(log, "contact_point", None)
    points = np.full(forces.shape, np.nan) if points is None else np.asarray(points, dtype=float)
    names = [str(n) for n in (getattr(log, "meta", {}) or {}).get("contact_objects") or ()]
    if len(names) != k:
        names = list(fallback)
    if len(names) != k:
        names = [f"object {j}" for j in range(k)]
    return names, points, forces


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
