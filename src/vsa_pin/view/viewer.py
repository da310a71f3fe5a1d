"""Live 3D view in the browser (meshcat): the link pose, and ghosts of θ, q̄ and q_d.

Optional part: needs ``meshcat`` (``pip install meshcat``), imported only here. Meshes come
from the arm's URDF through Pinocchio's own loader (``package://`` and relative paths
resolved); the page is served by meshcat on localhost and loads nothing from outside.

* The solid robot is the link pose q; translucent ghosts in distinct colours show the
  motor pose θ (orange), q̄ (green) and the target q_d (blue). Each is a node of the
  meshcat scene tree, toggled from the page's control panel or with :meth:`Viewer.show`.
  A ghost that coincides with the arm, or with a ghost drawn before it (θ, then q̄, then
  q_d), is hidden while it does (no point of it more than ``coincide`` [m] from where the
  other draws it: at rest q̄ = q, and surfaces in one place z-fight), as is a ghost with no
  state yet (its ``visuals`` node is hidden; the ghost's own node stays the user's toggle).
* The camera frames the bounding box of the arm's geometry (in a replay: over the run): the
  scene under ``/meshcat`` and meshcat's grid and axes are shifted together so that the box's
  centre is where the camera orbits, and the camera stands back until the box's bounding
  sphere fits its field of view.
* :meth:`Viewer.submit` hands a state to a drawing thread that keeps only the newest one:
  a live view drops frames and never waits for the browser.
* :meth:`Viewer.record` turns a :class:`~vsa_pin.SimLog` into a self-contained HTML
  animation (``static_html``) that replays with no server and no network.
* In Jupyter a viewer shows inline as the last expression of a cell (the live page in an
  iframe, like meshcat's ``jupyter_cell``), and so does the file ``log.to_html(path)``
  returns (a :class:`ReplayFile`: the page embedded in the notebook, like ``render_static``).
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
import html as html_text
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

from ..exceptions import ContactObjectError, ViewerUnavailable, VsaPinError
from .meshes import ghost_geometry, light_geometry
from ..dynamics.robot import VectorLike, VSARobot

__all__ = ["COINCIDE", "GHOSTS", "ReplayFile", "Viewer", "ViewerUnavailable", "inline_html"]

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
COINCIDE = 1e-3
"""Default ``coincide`` of :class:`Viewer` [m]: a ghost none of whose points lies farther than this
from the arm's (or an earlier ghost's) is hidden."""
FIELD_OF_VIEW = math.radians(75.0)  # meshcat's camera: vertical field of view (three.js PerspectiveCamera(75, ...))
FRAMING_MARGIN = 1.15  # the box fills at most 1 / 1.15 of the field of view
CAMERA_ELEVATION = math.radians(35.0)  # the camera looks down from 35° above the horizontal
CAMERA_AZIMUTH = math.radians(45.0)  # ... from 45° round from the x axis towards −y
MAX_FRAMING_SAMPLES = 60  # a replay frames the arm's box over at most this many of its samples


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
        coincide: A ghost no point of which lies farther than this [m] from where the arm (or a
            ghost drawn before it) has it is hidden while it does; 0 hides only exact copies.

    Attributes:
        url: The page to open in a browser.
        camera_target: The point of the world [m] the camera orbits: the centre of the framed box.
        camera_distance: How far the camera stands from ``camera_target`` [m].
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
        coincide: float = COINCIDE,
    ) -> None:
        meshcat, Visualizer = _meshcat()
        ghosts = tuple(ghosts)
        for g in ghosts:
            if g not in GHOSTS:
                raise VsaPinError(f"unknown ghost '{g}'; ghosts are: {', '.join(GHOSTS)}")
        for key, value in (("force_scale", force_scale), ("max_arrow", max_arrow)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise VsaPinError(f"{key} must be a positive number (got {value!r})")
        if isinstance(coincide, bool) or not (isinstance(coincide, (int, float)) and math.isfinite(coincide) and coincide >= 0):
            raise VsaPinError(f"coincide must be a distance ≥ 0 [m] (got {coincide!r})")
        self.robot = robot
        self.coincide = float(coincide)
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
        self._kinematics = robot.model.createData()
        self._spheres = _bounding_spheres([visual, simple])
        self._boxes = _local_boxes(visual)
        self._ghost_q: dict[str, np.ndarray | None] = {g: None for g in ghosts}  # the last pose drawn of each ghost
        self._ghost_shown: dict[str, bool] = {}
        for g in ghosts:  # hidden until a state is given for it (its geometry sits unplaced until then)
            self._set_ghost_visible(g, False)
        self._frame_camera([robot.default_pose()])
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
    def _frame_camera(self, poses: Iterable[Any]) -> None:
        """Frame the arm's geometry at ``poses`` (joint vectors [rad]) in a three-quarter view from above.

        The box that holds the arm's visual geometry at every pose (world frame, the robot at
        its base) is centred where the camera orbits: the scene under ``/meshcat`` and
        meshcat's grid and axes are shifted by minus its centre (the camera orbits its own
        origin and the scene keeps its own coordinates). The camera looks at it from
        35° above the horizontal and 45° round from the x axis towards −y, from the nearest distance
        [m] (at least 0.3 m) at which every corner of the box lies within 1/1.15 of the field
        of view (75°, up and across). The grid (meshcat's,
        20 m across, on the floor z = 0) is scaled to 4 × the arm's size, so its lines stay
        visible and the arm stands on it.
        """
        lo, hi = self._box(poses)
        centre = 0.5 * (lo + hi)
        ce, se, ca, sa = math.cos(CAMERA_ELEVATION), math.sin(CAMERA_ELEVATION), math.cos(CAMERA_AZIMUTH), math.sin(CAMERA_AZIMUTH)
        back = np.array([ce * ca, -ce * sa, se])  # from the centre towards the camera (world, z up)
        right = np.array([sa, ca, 0.0])
        up = np.cross(back, right)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - centre
        # each corner within the field of view (vertical, and as wide across: a landscape page shows more)
        spread = np.maximum(np.abs(corners @ up), np.abs(corners @ right)) * FRAMING_MARGIN / math.tan(0.5 * FIELD_OF_VIEW)
        distance = max(float(np.max(corners @ back + spread)), 0.3)
        radius = 0.5 * float(np.linalg.norm(hi - lo))
        horizontal = distance * ce
        cam = self.vis["/Cameras/default/rotated/<object>"]  # three.js frame: y up
        cam.set_property("position", [horizontal * ca, distance * se, horizontal * sa])  # three.js (x, z, −y) of world (x, y, z)
        shift = _placement(np.eye(3), -centre)
        for node in ("/meshcat", "/Axes"):
            self.vis[node].set_transform(shift)
        size = max(self._reach(), radius)
        self.vis["/Grid"].set_transform(shift @ np.diag([size / 5.0, size / 5.0, size / 5.0, 1.0]))  # 4 × size of 20 m
        self.camera_target = centre
        self.camera_distance = distance

    def _box(self, poses: Iterable[Any]) -> tuple[np.ndarray, np.ndarray]:
        """The world-frame box [m] (lower and upper corners) of the arm's visual geometry at ``poses``,
        with the base's origin in it; the base alone where the arm has no geometry."""
        r = self.robot
        base = r.base.homogeneous
        points = [base[:3, 3][None, :]]
        data = self._kinematics
        for q in poses:
            x = np.asarray(q, dtype=float)
            if x.shape != (r.nq,) or not np.isfinite(x).all():
                continue
            pin.forwardKinematics(r.model, data, r.configuration(x))
            for joint, local in self._boxes:
                m = base @ data.oMi[joint].homogeneous @ local[0]
                points.append(local[1] @ m[:3, :3].T + m[:3, 3])
        cloud = np.concatenate(points)
        return cloud.min(axis=0), cloud.max(axis=0)

    def _reach(self) -> float:
        """The farthest frame from the base at q = 0 [m], at least 0.3 m."""
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, self.robot.configuration(np.zeros(self.robot.nq)))
        return max(0.3, max(float(np.linalg.norm(f.translation)) for f in data.oMf))

    # ------------------------------------------------------------------ ghosts
    def _set_ghost_visible(self, name: str, shown: bool) -> None:
        """Show or hide a ghost's geometry (its ``visuals`` node), sending only a change."""
        if self._ghost_shown.get(name) is not shown:
            self.vis[self._viz[name].viewerVisualGroupName].set_property("visible", shown)
            self._ghost_shown[name] = shown

    def _placements(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The rotations (joints, 3, 3) and origins (joints, 3) [m] of the joints at pose ``q``."""
        r = self.robot
        pin.forwardKinematics(r.model, self._kinematics, r.configuration(q))
        rotations = np.array([m.rotation for m in self._kinematics.oMi])
        origins = np.array([m.translation for m in self._kinematics.oMi])
        return rotations, origins

    def find_visible_ghosts(self, q: Any, ghosts: dict[str, Any]) -> dict[str, bool]:
        """Which ghosts to show with the arm at ``q``: each ghost name → whether it is drawn.

        ``ghosts`` maps a ghost's name to its pose (a joint vector [rad], or None/NaN for none).
        A ghost is hidden where it has no pose, and where none of its points (the bounding
        spheres of the arm's and the ghosts' geometry) lies farther than ``coincide`` [m] from
        where the arm, or a ghost shown before it (θ, q̄, q_d), has it: surfaces in one place
        z-fight, and a ghost on the arm shows nothing the arm does not.
        """
        drawn = [self._placements(np.asarray(q, dtype=float))]
        shown: dict[str, bool] = {}
        for name in (g for g in GHOSTS if g in ghosts):
            value = ghosts[name]
            x = None if value is None else np.asarray(value, dtype=float)
            if x is None or x.shape != (self.robot.nq,) or not np.isfinite(x).all():
                shown[name] = False
                continue
            pose = self._placements(x)
            shown[name] = all(self._apart(pose, other) for other in drawn)
            if shown[name]:
                drawn.append(pose)
        return shown

    def _apart(self, a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> bool:
        """Whether some point of the arm's geometry lies farther than ``coincide`` [m] apart at poses a and b.

        For a sphere (centre c, radius ρ, on joint j) every point moves at most
        ‖(R_a c + p_a) − (R_b c + p_b)‖ + ρ · ∠(R_aᵀ R_b): the bound is exact at the centres.
        """
        joints, centres, radii = self._spheres
        if joints.size == 0:
            return bool(np.max(np.abs(a[1] - b[1]), initial=0.0) > self.coincide)
        ra, pa, rb, pb = a[0][joints], a[1][joints], b[0][joints], b[1][joints]
        moved = np.linalg.norm(np.einsum("kij,kj->ki", ra - rb, centres) + pa - pb, axis=1)
        cosine = np.clip(0.5 * (np.einsum("kij,kij->k", ra, rb) - 1.0), -1.0, 1.0)  # trace(R_aᵀ R_b) = 1 + 2 cos ∠
        return bool(np.max(moved + radii * np.arccos(cosine)) > self.coincide)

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

        A ghost given None keeps its pose, one given NaN has none (hidden); a ghost that
        coincides with the arm or an earlier ghost is hidden (:meth:`find_visible_ghosts`).

        ``forces`` is ``(points, forces)``: per object of ``robot.environment`` (in its order,
        that of ``contact_objects``) the contact point [m] and the force it exerts on the arm
        [N], both (objects, 3) in the world frame; an arrow is hidden where its point is NaN or
        its force zero. Without ``forces`` the arrows stay as they were.
        """
        r = self.robot
        self._sync_environment()
        q = r.vector(q)
        self._viz["link"].display(r.configuration(q))
        for name, value in (("theta", theta), ("qbar", qbar), ("q_des", q_des)):
            if value is not None and name in self._viz:
                x = np.asarray(value, dtype=float)
                if name == "theta" and x.shape == (r.nm,) and r.nm != r.nq:  # m motors: the ghost at their position coordinates
                    x = np.asarray(r.position_coordinates(x), dtype=float)
                self._ghost_q[name] = None if np.isnan(x).any() else r.vector(x, name)
        for name, shown in self.find_visible_ghosts(q, self._ghost_q).items():
            pose = self._ghost_q[name]
            if shown and pose is not None:
                self._viz[name].display(r.configuration(pose))
            self._set_ghost_visible(name, shown)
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
        A ghost is hidden in the frames where it coincides with the arm or an earlier ghost
        (:meth:`find_visible_ghosts`), or has no value (NaN). The camera frames the arm over the run.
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
        theta = log.theta if r.nm == r.nq else np.asarray(r.position_coordinates(log.theta))  # m motors: position coordinates
        sources = {"link": log.q, "theta": theta, "qbar": log.qbar, "q_des": log.q_des}
        ghosts = [name for name in self._viz if name != "link"]
        step = max(1, len(idx) // MAX_FRAMING_SAMPLES)
        self._frame_camera([np.asarray(log.q[i], dtype=float) for i in [*idx[::step], idx[-1]]])
        shown: dict[str, list[bool]] = {name: [] for name in ghosts}
        for f, i in enumerate(idx):
            q = np.asarray(sources["link"][i], dtype=float)
            visible = self.find_visible_ghosts(q, {name: sources[name][i] for name in ghosts})
            with anim.at_frame(self.vis, f) as frame:
                for name, viz in self._viz.items():
                    if name != "link":
                        shown[name].append(visible[name])
                        if not visible[name]:
                            continue  # hidden: its pose is not needed
                    x = q if name == "link" else np.asarray(sources[name][i], dtype=float)
                    if np.isnan(x).any():
                        continue
                    viz.viewer = frame  # Pinocchio's display, recorded into the animation frame
                    try:
                        viz.display(r.configuration(x))
                    finally:
                        viz.viewer = self.vis
        for name, seen in shown.items():  # a track only where the ghost comes and goes
            if len(set(seen)) > 1:
                for f, value in enumerate(seen):
                    with anim.at_frame(self.vis, f) as frame:
                        frame[self._viz[name].viewerVisualGroupName].set_property("visible", "boolean", value)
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

    def _repr_html_(self) -> str:
        """The live view inline in a notebook: the page of :attr:`url` in an iframe (while this viewer runs)."""
        return (
            f'<div style="height: {INLINE_HEIGHT}px; width: 100%; overflow-x: auto; overflow-y: hidden; resize: both">'
            f'<iframe src="{html_text.escape(self.url)}" style="width: 100%; height: 100%; border: none"></iframe></div>'
        )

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


INLINE_HEIGHT = 400
"""Height of a view shown inline in a notebook [px] (its frame can be resized from its corner)."""


def inline_html(page: str, height: int = INLINE_HEIGHT) -> str:
    """A self-contained page (a replay) as HTML for a notebook cell: in an iframe of its own
    (``srcdoc``), so that it keeps its scripts and needs no server; saved notebooks keep it."""
    return (
        f'<div style="height: {int(height)}px; width: 100%; overflow-x: auto; overflow-y: hidden; resize: both">'
        f'<iframe srcdoc="{html_text.escape(page, quote=True)}" style="width: 100%; height: 100%; border: none"></iframe></div>'
    )


_Path: Any = type(Path())  # the concrete class of this platform (Python < 3.12 subclasses only that)


class ReplayFile(_Path):
    """The HTML file of a replay (a ``pathlib.Path``); in a notebook it shows the replay inline."""

    def _repr_html_(self) -> str:
        return inline_html(self.read_text(encoding="utf-8"))


_Y_TO_Z = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # Rx(90°): meshcat's y axis onto z


def _local_boxes(geometry: Any) -> list[tuple[int, tuple[np.ndarray, np.ndarray]]]:
    """Per geometry object of a Pinocchio ``GeometryModel``: its parent joint and (its placement in
    the joint frame, the 8 corners [m] of its local bounding box)."""
    out = []
    for obj in geometry.geometryObjects:
        box = _aabb(obj)
        if box is None:
            continue
        lo, hi = box
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        out.append((int(obj.parentJoint), (obj.placement.homogeneous, corners)))
    return out


def _bounding_spheres(models: Iterable[Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bounding spheres of every geometry object of ``models`` on a moving joint: parent joints,
    centres in the joint frames (k, 3) [m] and radii (k,) [m]."""
    joints, centres, radii = [], [], []
    for model in models:
        for obj in model.geometryObjects:
            box = _aabb(obj)
            if box is None or obj.parentJoint == 0:
                continue
            lo, hi = box
            m = obj.placement
            joints.append(int(obj.parentJoint))
            centres.append(m.rotation @ (0.5 * (lo + hi)) + m.translation)
            radii.append(0.5 * float(np.linalg.norm(hi - lo)))
    return np.array(joints, dtype=int), np.array(centres, dtype=float).reshape(-1, 3), np.array(radii, dtype=float)


def _aabb(obj: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """A geometry object's local bounding box [m] (lower, upper corner), None if it has none or it is not finite."""
    try:
        geometry = obj.geometry
        geometry.computeLocalAABB()
        lo, hi = np.array(geometry.aabb_local.min_, dtype=float), np.array(geometry.aabb_local.max_, dtype=float)
    except Exception:  # a geometry type without a bounding box  # noqa: BLE001
        return None
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or np.any(hi < lo):
        return None
    return lo, hi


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
_VIEW_PATHS = ("/Cameras/", "/Grid", "/Axes", "/meshcat")  # the framing: applied first, before the meshes load


def _kind(url: str) -> bytes:
    for kind in _KIND_ORDER:
        if kind in _head(url):
            return kind
    return b""


def _head(url: str) -> bytes:
    """The first bytes of a command (its type and path)."""
    data = url.split(",", 1)[1][:128]
    return base64.b64decode(data + "==="[: (-len(data)) % 4])


def _path(head: bytes) -> str:
    """The path of a command from its first bytes (msgpack: ``path`` and a string of up to 255 bytes), or ''."""
    at = head.find(b"\xa4path")
    if at < 0 or at + 7 > len(head):
        return ""
    marker, start = head[at + 5], at + 6
    if 0xA0 <= marker <= 0xBF:
        length = marker - 0xA0
    elif marker == 0xD9:
        length, start = head[at + 6], at + 7
    else:
        return ""
    return head[start : start + length].decode("utf-8", "replace")


def _order(url: str) -> int:
    """Where a command goes: the camera and the framing of the scene first, then objects, poses and properties, the animation."""
    path = _path(_head(url))
    if _kind(url) in (b"set_transform", b"set_property") and (path in _VIEW_PATHS or path.startswith("/Cameras/")):
        return -1
    return _KIND_ORDER.get(_kind(url), 1)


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
    them one after the other instead: the camera and framing, objects, then poses and properties,
    then the animation."""
    found = list(_FETCH.finditer(html))
    if not found:
        return html
    urls = sorted((m.group(1) for m in found), key=_order)
    script = (
        "const vsaPinCommands = [\n" + ",\n".join(f'"{_gzipped(u)}"' for u in urls) + "];\n"
        "(async () => { for (const url of vsaPinCommands) {\n"
        "  const res = await fetch(url);\n"
        "  const body = url.startsWith('data:application/gzip') ? new Response(res.body.pipeThrough(new DecompressionStream('gzip'))) : res;\n"
        "  viewer.handle_command_bytearray(new Uint8Array(await body.arrayBuffer()));\n"
        "} })();\n"
    )
    return html[: found[0].start()] + script + html[found[-1].end() :]
