"""Compliant contact between the arm's collision geometry and the environment: depth → force → joint torques.

A link's collision shape with corners (a box, a convex hull) touches a half-space or a box at
each corner inside it, with that corner's own depth δ > 0 [m] below the plane, or below the
box's nearest face, and that face's normal n (from the link into the object): a face resting
on a face bears on its corners, as a contact manifold does. Each corner's depth depends on its
position alone, so the forces below are the gradient of the stored energy. In every other case
(a round link shape; a sphere, capsule, cylinder or mesh object; a box's edge across a shape
with no corner in the box) coal gives the one deepest point p, its depth and the normal.

The stiffness k is per object: each link shape touching it is one spring, on the pair's depth
d̂ = (Σ δᵢᵖ)^(1/p), the p-norm of its points' depths (:data:`DEPTH_NORM` p = 32, a smooth
maximum: n points at one depth δ give d̂ = δ n^(1/p)). With wᵢ = ∂d̂/∂δᵢ = (δᵢ/d̂)^(p−1), the
point's share, the object pushes the link at each point pᵢ with

    F̂ = max(0, k d̂ + d ḋ̂),   ḋ̂ = Σ wᵢ nᵢ · vᵢ              (never pulling;
                                                               law: hunt_crossley: k d̂ᵉ + d d̂ᵉ ḋ̂)
    F_t,i = −μ F̂ wᵢ tanh(|v_t| / v_s) v_t / |v_t|           (regularised Coulomb)
    Fᵢ = −F̂ wᵢ nᵢ + F_t,i

where vᵢ is the velocity of the link's material point at pᵢ and v_t its part tangent to the
surface. The pair's slip velocity v_s = √(v₀² + (μ F̂ Σwᵢ τ / m)²), with v₀ =
:data:`SLIP_VELOCITY`, τ = :data:`SLIP_TIME` and m the link shape's smallest effective mass
(:func:`smallest_masses`), keeps friction's slope at rest, μ F̂ Σwᵢ / v_s, under m / τ: it adds
no mode faster than 1/τ for the integrator to follow. Below the friction limit a point creeps
at v = v_s atanh(|F_t| / μ F̂ wᵢ): ≤ 0.55 v_s at half the limit. The law has no state: forces
follow from the plant's state alone. The stored energy is ½ k d̂² per touching pair
(k d̂ᵉ⁺¹/(e + 1) for Hunt–Crossley) (:meth:`ContactModel.potential`, part of
``Plant.energy()``), whose gradient the spring forces are; d and friction only dissipate, and
the cut at F̂ = 0 only drops stored energy, so H plus the dissipated energy does not rise.

Link shapes are the URDF's collision geometry (Pinocchio's ``GeometryModel``) of the moving
links: primitives as they are, meshes through their convex hull (coal's depth is meaningful on
convex shapes). A bounding sphere per link shape, tested against each object (exactly for a
half-space, box, sphere or capsule), culls the pairs that cannot touch before anything else. Forces enter the link dynamics as external spatial forces on the joints, in
Pinocchio's ABA, the same as Jᵀ F through the point Jacobians. Self-collision is not modelled.

The robot's base pose places it in the world: objects are kept in the base frame here,
and forces, points and the log are given in the world frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..model.environment import SIZE_RANGE, ContactObject
from ..exceptions import VsaPinError

__all__ = [
    "Contact", "ContactModel", "DEPTH_NORM", "LinkShape", "MASS_SAMPLES", "SHAPE_CODES", "SLIP_TIME", "SLIP_VELOCITY", "link_shapes",
    "smallest_masses",
]

FloatArray = NDArray[np.float64]

SLIP_VELOCITY = 1e-3
"""v₀ [m/s]: the smallest slip velocity v_s of the regularised Coulomb friction (the kernel's too)."""

SLIP_TIME = 1e-3
"""τ [s]: the friction's slope at rest, μ F_n / v_s, is at most m / τ on a link shape of effective mass m,
so friction adds no mode faster than 1/τ (the kernel's too)."""

DEPTH_NORM = 32.0
"""p: a link shape's depth in an object is the p-norm of its touching points' depths (the kernel's too)."""

MASS_SAMPLES = 32
"""Configurations (seeded) over which a link shape's smallest effective mass is taken."""

SHAPE_CODES = {"convex": 0, "box": 1, "sphere": 2, "capsule": 3, "cylinder": 4, "halfspace": 5}
"""How the compiled kernel names each coal shape (kernel.cpp, ``ShapeKind``)."""


@dataclass(frozen=True)
class LinkShape:
    """One collision shape of the arm: coal geometry fixed to a joint's frame.

    Attributes:
        name: The geometry object's name (from the URDF).
        joint: Pinocchio joint index (1-based; 0 is the fixed root).
        placement: The shape's pose in the joint frame.
        kind: ``"convex"``, ``"box"``, ``"sphere"``, ``"capsule"`` or ``"cylinder"``.
        params: Its dimensions for the kernel (box: edges; sphere: r; capsule, cylinder: r, length) [m].
        points: A convex shape's input points (its hull is built from them), else None.
        shape: The coal geometry.
        center: Bounding sphere centre in the joint frame [m].
        radius: Bounding sphere radius [m].
    """

    name: str
    joint: int
    placement: pin.SE3
    kind: str
    params: tuple[float, ...]
    points: FloatArray | None
    shape: Any
    center: FloatArray
    radius: float


def _hull(points: FloatArray) -> Any:
    """coal's convex hull of the points (qhull "Qt", as the kernel builds it)."""
    vec = coal.StdVec_Vec3s()
    for v in np.asarray(points, dtype=float):
        vec.append(v)
    return coal.ConvexBase.convexHull(vec, False, "Qt")


def _box_corners(half: FloatArray) -> FloatArray:
    """The 8 corners [m] of a box of half edges ``half``, centred at its origin (the kernel's order too)."""
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * half


def _primitive(geo: Any) -> tuple[str, tuple[float, ...], FloatArray | None]:
    """(kind, kernel params, corner points for the bounding sphere) of a coal primitive."""
    if isinstance(geo, coal.Box):
        h = np.asarray(geo.halfSide, dtype=float)
        return "box", tuple(2.0 * h), _box_corners(h)
    if isinstance(geo, coal.Sphere):
        return "sphere", (float(geo.radius),), None
    if isinstance(geo, coal.Capsule):
        return "capsule", (float(geo.radius), 2.0 * float(geo.halfLength)), None
    if isinstance(geo, coal.Cylinder):
        return "cylinder", (float(geo.radius), 2.0 * float(geo.halfLength)), None
    raise TypeError(type(geo).__name__)


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b of two 3-vectors (NumPy's cross costs tens of µs per call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _corners(shape: LinkShape) -> FloatArray | None:
    """The corners [m] of a box or a convex hull in its own frame (None for a round shape)."""
    if shape.kind == "convex":
        return np.array(shape.shape.points(), dtype=float)
    if shape.kind == "box":
        return _box_corners(0.5 * np.asarray(shape.params))
    return None


def _bounds(kind: str, params: Sequence[float], points: FloatArray | None) -> tuple[FloatArray, float]:
    """A bounding sphere (centre, radius) in the shape's own frame."""
    if points is not None:
        lo, hi = points.min(axis=0), points.max(axis=0)
        c = 0.5 * (lo + hi)
        return c, float(np.max(np.linalg.norm(points - c, axis=1)))
    if kind == "sphere":
        return np.zeros(3), float(params[0])
    if kind == "capsule":
        return np.zeros(3), float(params[0] + 0.5 * params[1])
    if kind == "cylinder":
        return np.zeros(3), float(math.hypot(params[0], 0.5 * params[1]))
    raise ValueError(kind)


def _check_size(name: str, numbers: FloatArray) -> None:
    """Refuse a link shape whose coordinates or sizes [m] are not finite or pass SIZE_RANGE (its hull would crash coal)."""
    reach = float(np.max(np.abs(numbers))) if numbers.size else 0.0
    if not math.isfinite(reach) or reach > SIZE_RANGE[1]:
        raise VsaPinError(
            f"collision geometry '{name}' of the arm reaches {reach:.3g} m from its frame; a link's collision shapes must lie "
            f"within 1e{round(math.log10(SIZE_RANGE[1]))} m of it (a mesh scale or unit mistake in the URDF?)"
        )


def link_shapes(model: pin.Model, geometry: pin.GeometryModel) -> tuple[LinkShape, ...]:
    """The arm's collision shapes that move (not those of the fixed base): meshes as convex hulls, primitives as
    they are; other geometry is left out."""
    out = []
    for obj in geometry.geometryObjects:
        if obj.parentJoint == 0:  # fixed to the base: it cannot move, and what touches it moves nothing
            continue
        geo = obj.geometry
        points: FloatArray | None
        params: tuple[float, ...] = ()
        if isinstance(geo, (coal.BVHModelBase, coal.ConvexBase)):
            points = np.array(geo.vertices() if isinstance(geo, coal.BVHModelBase) else geo.points(), dtype=float).reshape(-1, 3)
            if len(points) < 4:
                continue
            _check_size(obj.name, points)
            shape, kind = _hull(points), "convex"
        else:
            try:
                kind, params, points = _primitive(geo)
            except TypeError:
                continue
            _check_size(obj.name, np.asarray(params))
            shape = geo
        c, r = _bounds(kind, params, points)
        placement = pin.SE3(obj.placement)
        out.append(LinkShape(
            obj.name, int(obj.parentJoint), placement, kind, params, points if kind == "convex" else None, shape,
            placement.act(c), r,
        ))
    return tuple(out)


def smallest_masses(model: pin.Model, links: Sequence[LinkShape]) -> FloatArray:
    """Per link shape, the smallest effective mass [kg] of its bounding sphere's centre: 1 / λ_max(J M⁻¹ Jᵀ) with J the
    point's 3 × n Jacobian, over the neutral configuration and :data:`MASS_SAMPLES` seeded ones within the joint limits
    (±π where unlimited). The friction's slope at rest is kept below this mass over :data:`SLIP_TIME`."""
    if not links:
        return np.zeros(0)
    data = model.createData()
    rng = np.random.default_rng(0)
    neutral = pin.neutral(model)
    configs = [neutral]
    for _ in range(MASS_SAMPLES):  # a uniform turn of every joint, within its limits
        q = pin.integrate(model, neutral, rng.uniform(-math.pi, math.pi, model.nv))
        configs.append(np.clip(q, model.lowerPositionLimit, model.upperPositionLimit))
    joints = np.array([s.joint for s in links])
    centers = np.array([s.center for s in links]).reshape(-1, 3)
    used = np.unique(joints)
    mass = np.full(len(links), np.inf)
    for qc in configs:
        pin.computeJointJacobians(model, data, qc)
        minv = pin.computeMinverse(model, data, qc)
        minv = np.triu(minv) + np.triu(minv, 1).T
        jac = {int(j): np.reshape(pin.getJointJacobian(model, data, int(j), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED), (6, model.nv))
               for j in used}
        J = np.array([jac[int(j)] for j in joints])  # (shapes, 6, n)
        r = np.einsum("sij,sj->si", np.array([data.oMi[int(j)].rotation for j in joints]), centers)
        Jp = J[:, :3] - np.cross(r[:, :, None], J[:, 3:], axisa=1, axisb=1, axisc=1)  # v_c = v_o + ω × r
        top = np.linalg.eigvalsh(Jp @ minv @ np.swapaxes(Jp, 1, 2))[:, -1]
        mass = np.minimum(mass, np.where(top > 0, 1.0 / np.where(top > 0, top, 1.0), np.inf))
    return mass


@dataclass(frozen=True)
class _Object:
    """An environment object in the robot's base frame, ready for coal."""

    source: ContactObject
    kind: str
    params: tuple[float, ...]
    points: FloatArray | None
    shape: Any
    pose: pin.SE3  # in the base frame (identity for a half-space: its normal and offset are in the base frame)
    center: FloatArray | None  # bounding sphere in the base frame (None: a half-space)
    radius: float
    normal: FloatArray | None
    offset: float


def _prepare(obj: ContactObject, base_inv: pin.SE3) -> _Object:
    """The object in the base frame: coal shape, pose and bounding sphere."""
    if obj.shape == "plane":
        n_w = np.asarray(obj.normal, dtype=float)
        n = base_inv.rotation @ n_w
        offset = float(obj.offset or 0.0) + float(n @ base_inv.translation)  # n_b · x_b = n_w · x_w − n_w · t_base
        return _Object(obj, "halfspace", (*n, offset), None, coal.Halfspace(n, offset), pin.SE3.Identity(), None, 0.0, n, offset)
    pose = base_inv * obj.pose
    points = None
    if obj.shape == "box":
        params: tuple[float, ...] = tuple(obj.size or ())
        shape: Any = coal.Box(*params)
        c, r = np.zeros(3), 0.5 * float(np.linalg.norm(params))
    elif obj.shape == "sphere":
        params = (float(obj.radius or 0.0),)
        shape = coal.Sphere(params[0])
        c, r = np.zeros(3), params[0]
    elif obj.shape in ("capsule", "cylinder"):
        params = (float(obj.radius or 0.0), float(obj.length or 0.0))
        shape = (coal.Capsule if obj.shape == "capsule" else coal.Cylinder)(*params)
        c, r = _bounds(obj.shape, params, None)
    else:  # a mesh: its convex hull
        points = np.array(obj.vertices, dtype=float)
        shape = _hull(points)
        params = ()
        c, r = _bounds("convex", (), points)
    kind = "convex" if obj.shape == "mesh" else obj.shape
    return _Object(obj, kind, params, points, shape, pose, pose.act(c), r, None, 0.0)


def _corner_depths(prep: _Object, world: FloatArray) -> tuple[FloatArray, FloatArray, bool]:
    """Each corner's penetration [m] into a half-space or a box (≤ 0 outside), its normal (from the link
    into the object; base frame, rows of (corners, 3)), and whether an axis of the box separates the shape from it.

    A half-space: the depth below its plane. A box: the depth below its nearest face, the way
    out of the box, so a corner past a face's plane beside the box does not count. Each
    corner's depth depends on its position alone, so the pairs' Σ ½ k d̂² is a potential and its
    forces are exactly its gradient. A box's face touched by a flat face gives every corner of it
    its depth below that face; the deepest is coal's penetration depth there.
    """
    if prep.kind == "halfspace":
        normal = np.asarray(prep.normal)
        return prep.offset - world @ normal, np.broadcast_to(-normal, world.shape), False
    rot, half = np.asarray(prep.pose.rotation), 0.5 * np.asarray(prep.params)
    local = (world - np.asarray(prep.pose.translation)) @ rot  # Rᵀ (p − t), row by row
    inside = np.concatenate([half - local, half + local], axis=1)  # below the faces +x +y +z, then −x −y −z
    face = np.argmin(inside, axis=1)
    depth = inside[np.arange(len(world)), face]
    outward = np.zeros((len(world), 3))
    outward[np.arange(len(world)), face % 3] = np.where(face < 3, 1.0, -1.0)
    separated = bool(np.any(inside.max(axis=0) <= 0.0))  # the shape wholly beyond some face's plane
    return depth, -(outward @ rot.T), separated


def _gaps(prep: _Object, centers: FloatArray) -> FloatArray:
    """Distance [m] from each point to the object (≤ 0 inside; a mesh: to its bounding sphere)."""
    if prep.kind == "halfspace":
        return centers @ np.asarray(prep.normal) - prep.offset
    if prep.kind in ("box", "capsule", "cylinder"):
        local = (centers - prep.pose.translation) @ prep.pose.rotation  # Rᵀ (c − t), row by row
        if prep.kind == "box":
            half = 0.5 * np.asarray(prep.params)
            return np.linalg.norm(local - np.clip(local, -half, half), axis=1)
        r, half_length = prep.params[0], 0.5 * prep.params[1]
        axis = np.zeros_like(local)
        axis[:, 2] = np.clip(local[:, 2], -half_length, half_length)
        return np.linalg.norm(local - axis, axis=1) - r
    return np.linalg.norm(centers - np.asarray(prep.center), axis=1) - prep.radius  # a sphere; a mesh's bounding sphere


@dataclass(frozen=True)
class Contact:
    """One touching point at one instant, in the world frame.

    Attributes:
        obj: Index of the environment object.
        link: Index of the link shape (:attr:`ContactModel.links`).
        depth: Penetration δ [m] (> 0).
        normal: Unit normal from the link into the object.
        point: The link's deepest point, where the force acts [m].
        force: The force the object exerts on the link [N].
    """

    obj: int
    link: int
    depth: float
    normal: FloatArray
    point: FloatArray
    force: FloatArray


class ContactModel:
    """The arm's collision shapes against one environment's objects (module doc).

    Args:
        model: The arm's Pinocchio model.
        links: Its collision shapes (:func:`link_shapes`).
        objects: The environment's objects, in order.
        base: The robot's base pose in the world.

    Attributes:
        links: The link shapes.
        objects: The :class:`~vsa_pin.environment.ContactObject` s.
        names: The objects' names (the order of ``SimLog.contact_force``).
        masses: Per link shape, its smallest effective mass [kg] (:func:`smallest_masses`), which sets
            the friction's slip velocity.
    """

    def __init__(self, model: pin.Model, links: Sequence[LinkShape], objects: Sequence[ContactObject], base: pin.SE3) -> None:
        self.model = model
        self.data = model.createData()
        self.links = tuple(links)
        self.objects = tuple(objects)
        self.names = tuple(o.name for o in objects)
        self.base = pin.SE3(base)
        self._base_r = np.asarray(self.base.rotation)
        self._prepared = tuple(_prepare(o, self.base.inverse()) for o in self.objects)
        self._request = coal.CollisionRequest()
        self._request.enable_contact = True
        self._request.num_max_contacts = 1
        self._request.security_margin = 0.0

        self._k = np.array([o.stiffness for o in self.objects])
        self._d = np.array([o.damping for o in self.objects])
        self._mu = np.array([o.friction for o in self.objects])
        self._hc = np.array([o.law == "hunt_crossley" for o in self.objects])
        self._e = np.array([o.exponent if o.law == "hunt_crossley" else 1.0 for o in self.objects])
        self._joint = np.array([s.joint for s in self.links], dtype=np.intp)
        self._center = np.array([s.center for s in self.links]).reshape(-1, 3)
        self._radius = np.array([s.radius for s in self.links])
        self._zero = [pin.Force.Zero() for _ in range(model.njoints)]
        self._corners = [_corners(s) for s in self.links]
        self.masses = smallest_masses(model, self.links)

    @property
    def empty(self) -> bool:
        """Whether nothing can touch (no object, or no collision shape on the arm)."""
        return not self.objects or not self.links

    # ------------------------------------------------------------------ detection
    def _candidates(self, data: pin.Data) -> list[tuple[int, int]]:
        """(link, object) pairs whose bounding sphere reaches the object (exactly for a half-space, box, sphere or
        capsule, through the capsule around a cylinder, and the bounding sphere of a mesh): the only ones coal is asked about."""
        omi = data.oMi
        rot = np.array([omi[j].rotation for j in range(self.model.njoints)])
        trans = np.array([omi[j].translation for j in range(self.model.njoints)])
        centers = np.einsum("kij,kj->ki", rot[self._joint], self._center) + trans[self._joint]
        pairs = []
        for o, prep in enumerate(self._prepared):
            pairs += [(int(g), o) for g in np.flatnonzero(_gaps(prep, centers) <= self._radius)]
        return pairs

    def _touch(self, data: pin.Data, g: int, o: int) -> list[tuple[float, FloatArray, FloatArray]]:
        """The touching points [(δ, n, p)] of link shape g in object o, base frame (none if they do not touch).

        A shape with corners (a box, a convex hull) against a half-space or a box touches at each
        corner inside the object, with the corner's own depth (:func:`_corner_depths`): a face
        resting on a face bears on all its corners. Otherwise (a round link shape, a sphere,
        capsule, cylinder or mesh object, or a box's edge across a shape with no corner in the
        box) coal gives the one deepest point, its depth and the normal.
        """
        link, prep = self.links[g], self._prepared[o]
        placement = data.oMi[link.joint] * link.placement
        corners = self._corners[g]
        if corners is not None and prep.kind in ("halfspace", "box"):  # the corners inside, exactly, without coal
            world = corners @ np.asarray(placement.rotation).T + np.asarray(placement.translation)
            depths, normals, separated = _corner_depths(prep, world)
            inside = np.flatnonzero(depths > 0.0)
            if inside.size or separated or prep.kind == "halfspace":
                return [(float(depths[i]), np.array(normals[i]), world[i]) for i in inside]
        result = coal.CollisionResult()  # a round shape, another object, or a box edge across the shape: coal's deepest point
        coal.collide(
            link.shape, coal.Transform3s(placement.rotation, placement.translation),
            prep.shape, coal.Transform3s(prep.pose.rotation, prep.pose.translation), self._request, result,
        )
        if not result.isCollision():
            return []
        c = result.getContact(0)
        depth = -float(c.penetration_depth)
        if not depth > 0.0:
            return []
        return [(depth, np.array(c.normal, dtype=float), np.array(c.getNearestPoint1(), dtype=float))]

    def _forces(
        self, data: pin.Data, with_velocity: bool
    ) -> tuple[list[tuple[int, int, float, FloatArray, FloatArray, FloatArray]], float]:
        """(link, object, δ, n, p, F) in the base frame for every touching point, after forward kinematics; and the
        contact energy [J] (per touching pair of a link shape and an object, :meth:`_stored` of its depth d̂)."""
        out, energy = [], 0.0
        for g, o in self._candidates(data):
            points = self._touch(data, g, o)
            if not points:
                continue
            depth, forces = self._law(data, g, o, points, with_velocity)
            energy += self._stored(o, depth)
            out += [(g, o, dp, n, p, f) for (dp, n, p), f in zip(points, forces)]
        return out, energy

    def _law(
        self, data: pin.Data, g: int, o: int, points: list[tuple[float, FloatArray, FloatArray]], with_velocity: bool
    ) -> tuple[float, list[FloatArray]]:
        """The pair's depth d̂ [m] and the force on the link at each of its touching points [N], base frame.

        d̂ = ‖δ‖_p over the points (:data:`DEPTH_NORM`), each point's share wᵢ = ∂d̂/∂δᵢ = (δᵢ/d̂)^(p−1);
        F̂ = max(0, k d̂ + d ḋ̂) with ḋ̂ = Σ wᵢ nᵢ · vᵢ, pushing F̂ wᵢ at point i against nᵢ
        (Hunt–Crossley: k d̂ᵉ + d d̂ᵉ ḋ̂), and the regularised Coulomb friction of that load with
        the pair's slip velocity v_s = √(v₀² + (μ F̂ Σwᵢ τ / m)²).
        """
        k, d, mu = self._k[o], self._d[o], self._mu[o]
        deepest = max(dp for dp, _, _ in points)
        if len(points) == 1:
            depth, weights = deepest, [1.0]
        else:
            ratios = [dp / deepest for dp, _, _ in points]
            total = 0.0
            for r in ratios:  # in order, as the kernel adds them
                total += r**DEPTH_NORM
            depth = deepest * total ** (1.0 / DEPTH_NORM)
            shrink = total ** (-1.0 / DEPTH_NORM)
            weights = [(r * shrink) ** (DEPTH_NORM - 1.0) for r in ratios]
        if self._hc[o]:  # Hunt–Crossley: k d̂ᵉ and d d̂ᵉ ḋ̂
            power = depth ** self._e[o]
            spring, damp = k * power, d * power
        else:
            spring, damp = k * depth, d
        if not with_velocity:
            return depth, [-(spring * w) * n for w, (_, n, _) in zip(weights, points)]
        joint = self.links[g].joint
        vw = data.oMi[joint].act(data.v[joint])
        lin, ang = np.asarray(vw.linear), np.asarray(vw.angular)
        velocities = [lin + _cross(ang, p) for _, _, p in points]
        rates = [float(n @ vp) for (_, n, _), vp in zip(points, velocities)]
        rate = share = 0.0
        for w, r in zip(weights, rates):
            rate += w * r
            share += w
        fn = max(0.0, spring + damp * rate)
        forces = [-(fn * w) * n for w, (_, n, _) in zip(weights, points)]
        if mu > 0.0 and fn > 0.0:
            load = mu * fn * share
            slip = math.hypot(SLIP_VELOCITY, load * SLIP_TIME / self.masses[g])
            for i, ((_, n, _), vp, r) in enumerate(zip(points, velocities, rates)):
                vt = vp - r * n
                s = math.sqrt(float(vt @ vt)) / slip
                gain = math.tanh(s) / s if s > 1e-12 else 1.0  # tanh(s)/s → 1 at rest: F_t → −μ F_n v_t / v_s
                forces[i] = forces[i] - (mu * fn * weights[i] * gain / slip) * vt
        return depth, forces

    # ------------------------------------------------------------------ for the dynamics
    def joint_forces(self, qc: FloatArray, dq: FloatArray) -> list[pin.Force] | None:
        """The contact forces as spatial forces on the joints (local frames, Pinocchio's ``fext``), or None if nothing touches.

        ``qc`` is Pinocchio's configuration, ``dq`` the joint velocities [rad/s].
        """
        data = self.data
        pin.forwardKinematics(self.model, data, qc, dq)
        touching, _ = self._forces(data, True)
        if not touching:
            return None
        wrench: dict[int, FloatArray] = {}  # per joint: (force, moment about the base origin), base frame
        for g, _o, _depth, _n, p, force in touching:
            joint = self.links[g].joint
            w = wrench.setdefault(joint, np.zeros(6))
            w[:3] += force
            w[3:] += _cross(p, force)
        fext = [f.copy() for f in self._zero]
        for joint, w in wrench.items():
            fext[joint] = data.oMi[joint].actInv(pin.Force(w[:3], w[3:]))
        return fext

    def potential(self, qc: FloatArray) -> float:
        """The contact springs' energy Σ ½ k d̂² [J] (over the touching pairs) at Pinocchio configuration ``qc``."""
        if self.empty:
            return 0.0
        data = self.data
        pin.forwardKinematics(self.model, data, qc)
        return self._forces(data, False)[1]

    def _stored(self, o: int, depth: float) -> float:
        """The energy [J] of object o's spring at a pair's depth d̂: ½ k d̂², or k d̂ᵉ⁺¹/(e + 1)."""
        if self._hc[o]:
            e = self._e[o]
            return float(self._k[o] * depth ** (e + 1.0) / (e + 1.0))
        return float(0.5 * self._k[o] * depth**2)

    def contacts(self, qc: FloatArray, dq: FloatArray) -> list[Contact]:
        """Every touching point at (``qc``, ``dq``), in the world frame."""
        return self._contacts(qc, dq)[0]

    def _contacts(self, qc: FloatArray, dq: FloatArray) -> tuple[list[Contact], float]:
        """Every touching point at (``qc``, ``dq``), in the world frame, and the contact energy [J]."""
        if self.empty:
            return [], 0.0
        data = self.data
        pin.forwardKinematics(self.model, data, qc, dq)
        b = self.base
        touching, energy = self._forces(data, True)
        return [
            Contact(o, g, depth, self._base_r @ n, b.act(p), self._base_r @ force)
            for g, o, depth, n, p, force in touching
        ], energy

    def per_object(self, qc: FloatArray, dq: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """Per object, world frame: total force on the arm [N] (objects, 3), force-weighted point [m] (NaN: no
        contact), deepest penetration [m] (objects,); and the contact energy [J]."""
        m = len(self.objects)
        force, point, depth = np.zeros((m, 3)), np.full((m, 3), np.nan), np.zeros(m)
        if self.empty:
            return force, point, depth, 0.0
        weighted, weight = np.zeros((m, 3)), np.zeros(m)
        contacts, energy = self._contacts(qc, dq)
        for c in contacts:
            force[c.obj] += c.force
            w = float(np.linalg.norm(c.force)) + 1e-300
            weighted[c.obj] += w * c.point
            weight[c.obj] += w
            depth[c.obj] = max(depth[c.obj], c.depth)
        hit = weight > 0
        point[hit] = weighted[hit] / weight[hit, None]
        return force, point, depth, energy

    def kernel_setting(self) -> tuple[list[tuple[Any, ...]], list[tuple[Any, ...]]]:
        """The link shapes and objects as the compiled kernel takes them (``Robot.set_contacts``)."""
        links = [
            (s.joint, np.asarray(s.placement.homogeneous), SHAPE_CODES[s.kind], [*(float(v) for v in s.params), float(self.masses[g])],
             np.zeros((0, 3)) if s.points is None else np.ascontiguousarray(s.points), np.asarray(s.center), s.radius)
            for g, s in enumerate(self.links)
        ]
        objects = [
            (SHAPE_CODES[p.kind], [float(v) for v in p.params],
             np.zeros((0, 3)) if p.points is None else np.ascontiguousarray(p.points), np.asarray(p.pose.homogeneous),
             np.zeros(3) if p.center is None else np.asarray(p.center), p.radius, p.source.stiffness, p.source.damping,
             p.source.friction, float(self._e[i]) if self._hc[i] else 0.0)
            for i, p in enumerate(self._prepared)
        ]
        return links, objects
