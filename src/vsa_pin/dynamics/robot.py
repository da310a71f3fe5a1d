"""`VSARobot`: a Pinocchio model of the links plus one elastic actuator per joint.

Every vector here is one entry per elastic joint, in Pinocchio's ``model.names`` order,
whatever Pinocchio's configuration layout: a continuous joint is an angle [rad] here and a
(cos, sin) pair only inside Pinocchio. Nothing above this module sees a Pinocchio ``q``.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..backends import Backend, select_backend
from .contact import ContactModel, link_shapes
from ..model.environment import Environment
from ..exceptions import (
    ContactObjectError,
    ConvergenceError,
    SpecError,
    UnknownJointError,
    UrdfError,
    VsaPinError,
)
from ..model.actuators import ActuatorLayout, ElasticModel
from ..model.perturbation import Payload, Perturbation, as_payload, perturbation_offset
from ..model.spec import JointSpec, VSASpec, load_spec
from ..model.springs import PassiveJoint, PreparedBank, SpringBank
from ..model.stops import stop_potential, stop_torque
from ..model.urdf import RobotDescription, build_model, joint_kind, resolve_urdf

if TYPE_CHECKING:
    from .conditions import ConditionReport

__all__ = ["VSARobot", "load_robot"]

FloatArray = NDArray[np.float64]
VectorLike = ArrayLike | Mapping[str, float]


def _frozen(values: Sequence[float] | FloatArray) -> FloatArray:
    a = np.array(values, dtype=float)
    a.flags.writeable = False
    return a


class VSARobot:
    """A robot arm with variable stiffness (or series elastic) actuators, model (53)–(55).

    Build it with :func:`load_robot` (a YAML file) or :meth:`from_dict`.

    Attributes:
        spec: The validated spec.
        description: Where the URDF is and how its package paths resolve.
        model: Pinocchio model of the links, locked joints removed.
        data: Pinocchio data for ``model`` (used by this object's methods).
        joints: The :class:`~vsa_pin.spec.JointSpec` of each elastic joint.
        joint_names: Elastic joints, Pinocchio order.
        joint_kinds: ``"revolute"``, ``"continuous"`` or ``"prismatic"`` per joint.
        springs: The springs ψ of the joints.
        actuated: Per motor, whether it is driven (``motor: false`` in the spec: the
            spring is anchored at θ = 0 and the motor torque does not reach it).
        motor_inertia: B [kg m^2] per motor, reflected to the joint side.
        inverse_motor_inertia: B⁻¹ [1/(kg m^2)] per motor, 0 where no motor drives the joint
            (its anchor does not move).
        link_damping: D_q [N m s/rad] per joint.
        motor_damping: D_θ [N m s/rad] per motor.
        max_deflection: Mechanical limit of |θ − q| [rad] per joint (θ the position coordinate).
        max_motor_torque: |τ_m| each drive can give [N m] (inf: no limit), per motor.
        max_motor_speed: v_max [rad/s] per motor (inf: no limit): driving, the drive gives at most
            max_motor_torque · (1 − |θ̇|/v_max), nothing past v_max; braking, max_motor_torque
            (:func:`~vsa_pin.dynamics.plant.saturate_drive`, applied by ``simulate`` once per control cycle).
        motor_friction: Coulomb friction f on each motor [N m], applied as f tanh(θ̇ / 0.01 rad/s).
        holding_torque: Static friction [N m] per motor (0: none): a motor at rest stays there while the torque on it
            is at most this (stick–slip, :class:`~vsa_pin.Plant`).
        motor_joint: Per motor, the index of the joint it acts on.
        stiffness_joints: The joints with a stiffness coordinate (a stiffness motor or a pair), in joint order.
        motor_lower, motor_upper: Each motor's range [rad] (±inf for ordinary motors).
        motor_stop_stiffness, motor_stop_damping: The compliant stops past a motor's range [N m/rad,
            N m s/rad] (0 where the range is unbounded).
        stiffness_lower, stiffness_upper: The range of each stiffness coordinate s [rad] (m − n entries).
        end_stop_stiffness, end_stop_damping: Compliant stops at the position limits [N m/rad,
            N m s/rad] (0: none): see :meth:`end_stop_torque`.
        lower_limit, upper_limit: Joint position limits [rad or m] (±inf for continuous joints).
        base: The robot's base pose in the world (``pin.SE3``, the spec's ``base:``); gravity is the world's.
        environment: The :class:`~vsa_pin.Environment` the arm can touch (the spec's
            ``environment:``); add or remove objects between runs, or assign a new one.
        engine: The robot's :class:`~vsa_pin.backends.Backend`, chosen once here: where the
            q̄ solve, (66), the plant's steps and batch energies run. :attr:`backend` names it.
        native_reason: Why the backend is not the compiled kernel ("" when it is).

    Args:
        spec: The validated spec.
        native: Use the compiled kernel for the q̄ solve, (66) and the plant: None (the
            default, see :func:`~vsa_pin.backends.set_default_backend`) when it is built and
            knows every spring, True to require it (:class:`~vsa_pin.NativeUnavailable`
            says why not), False for pure Python.
    """

    def __init__(
        self, spec: VSASpec, native: bool | None = None, *, perturbations: Sequence[Perturbation] = ()
    ) -> None:
        self.spec = spec
        self.perturbations: tuple[Perturbation, ...] = tuple(perturbations)
        self._native = native
        self.description: RobotDescription = resolve_urdf(
            spec.urdf, spec.base_dir, file=spec.file, package_dirs=spec.package_dirs
        )

        def edit(model: pin.Model) -> None:
            for p in self.perturbations:
                p.edit_model(model, self.description.urdf_path)

        self.model, movable = build_model(
            self.description, spec.locked_joints, file=spec.file, edit=edit if self.perturbations else None
        )
        if spec.gravity is not None:
            self.model.gravity.linear = np.array(spec.gravity)
        self.base: pin.SE3 = spec.base.se3
        if not np.array_equal(self.base.rotation, np.eye(3)):  # gravity is the world's: in the base frame
            self.model.gravity.linear = self.base.rotation.T @ np.array(self.model.gravity.linear)
        self._environment = Environment(spec.environment)
        self._contact: ContactModel | None = None
        self._contact_env: Environment | None = None  # the environment and version _contact was built for
        self._contact_version = -1
        self.data = self.model.createData()
        model = self.model
        self.joint_names: tuple[str, ...] = tuple(model.names[i] for i in range(1, model.njoints))
        self.joint_kinds: tuple[str, ...] = tuple(
            joint_kind(model, i) or "" for i in range(1, model.njoints)
        )
        self.joints: tuple[JointSpec, ...] = spec.resolve(self.joint_names, movable)
        for p in self.perturbations:
            self.joints = p.edit_joints(self.joints, self.joint_names)
        self.springs = SpringBank([j.spring for j in self.joints], self.joint_names)
        self._passive = np.array([isinstance(j.spring, PassiveJoint) for j in self.joints])
        effort = [float(model.effortLimit[model.joints[i].idx_v]) for i in range(1, model.njoints)]
        try:
            self._layout = ActuatorLayout(self.joints, effort)
        except SpecError as e:
            raise e.located(spec.file) from None
        self._elastic = ElasticModel(self._layout, self.joints)
        self.motor_joint: NDArray[np.intp] = self._layout.motor_joint
        self.motor_joint.flags.writeable = False
        self.stiffness_joints: NDArray[np.intp] = self._layout.stiffness_joints
        self.stiffness_joints.flags.writeable = False
        self.link_damping = _frozen([j.link_damping for j in self.joints])
        self.max_deflection = _frozen([j.max_deflection for j in self.joints])
        if not self._layout.has_stiffness_motors:  # one motor per joint: the values as they always were
            self.actuated = _frozen([j.motor for j in self.joints]).astype(bool)
            self.motor_inertia = _frozen([j.motor_inertia for j in self.joints])
            self.inverse_motor_inertia = _frozen(np.where(self.actuated, 1.0 / self.motor_inertia, 0.0))
            self.motor_damping = _frozen([j.motor_damping for j in self.joints])
            self.max_motor_torque = _frozen([
                (effort[k] if effort[k] > 0 else math.inf) if j.max_motor_torque == "urdf" else float(j.max_motor_torque)
                for k, j in enumerate(self.joints)
            ])
            self.motor_friction = _frozen([j.motor_friction for j in self.joints])
            self.max_motor_speed = _frozen([j.max_motor_speed for j in self.joints])
            self.holding_torque = _frozen([j.holding_torque for j in self.joints])
        else:  # m motors: the layout's per-motor values
            lay = self._layout
            self.actuated = _frozen(lay.actuated).astype(bool)
            self.motor_inertia = _frozen(lay.motor_inertia)
            self.inverse_motor_inertia = _frozen(np.where(self.actuated, 1.0 / self.motor_inertia, 0.0))
            self.motor_damping = _frozen(lay.motor_damping)
            self.max_motor_torque = _frozen(lay.max_motor_torque)
            self.motor_friction = _frozen(lay.motor_friction)
            self.max_motor_speed = _frozen(lay.max_motor_speed)
            self.holding_torque = _frozen(lay.holding_torque)
        self.motor_lower = _frozen(self._layout.motor_lower)
        self.motor_upper = _frozen(self._layout.motor_upper)
        self.motor_stop_stiffness = _frozen(self._layout.motor_stop_stiffness)
        self.motor_stop_damping = _frozen(self._layout.motor_stop_damping)
        self.stiffness_lower = _frozen(self._layout.stiffness_lower)
        self.stiffness_upper = _frozen(self._layout.stiffness_upper)
        self.end_stop_stiffness = _frozen([j.end_stops[0] for j in self.joints])
        self.end_stop_damping = _frozen([j.end_stops[1] for j in self.joints])
        lower, upper = [], []
        idx_q = [model.joints[i].idx_q for i in range(1, model.njoints)]
        for kind, iq in zip(self.joint_kinds, idx_q):
            if kind == "continuous":
                lower.append(-math.inf)
                upper.append(math.inf)
            else:
                lower.append(float(model.lowerPositionLimit[iq]))
                upper.append(float(model.upperPositionLimit[iq]))
        self.lower_limit = _frozen(lower)
        self.upper_limit = _frozen(upper)
        cont = [i for i, k in enumerate(self.joint_kinds) if k == "continuous"]
        self._cont_v = np.array(cont, dtype=np.intp)
        self._cont_q = np.array([idx_q[i] for i in cont], dtype=np.intp)
        self._rest_v = np.array([i for i in range(len(idx_q)) if i not in cont], dtype=np.intp)
        self._rest_q = np.array([idx_q[i] for i in self._rest_v], dtype=np.intp)
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        self._cache: dict[Any, Any] = {}
        self._sigma = _frozen([j.sigma for j in self.joints])
        self._bank = self.springs.prepare(self._sigma)
        self.engine: Backend
        self.engine, self.native_reason = select_backend(self, native)

    @property
    def backend(self) -> str:
        """``"native"`` (the compiled kernel runs the hot loops) or ``"python"``: the name of :attr:`engine`."""
        return self.engine.name

    @property
    def environment(self) -> Environment:
        """The objects the arm can touch (see :mod:`vsa_pin.environment`)."""
        return self._environment

    @environment.setter
    def environment(self, value: Environment) -> None:
        if value is None:
            raise ContactObjectError(
                "robot.environment must be an Environment or a list of objects (got None); "
                "for no objects assign Environment() or call robot.environment.clear()"
            )
        if not isinstance(value, Environment):
            value = Environment(value)
        self._environment = value

    def collision_geometry(self) -> pin.GeometryModel:
        """The URDF's collision geometry on this model (Pinocchio's ``GeometryModel``), loaded once."""

        def load() -> pin.GeometryModel:
            d = self.description
            if d.missing_packages:
                raise UrdfError(
                    d.source,
                    f"package {', '.join(repr(n) for n in d.missing_packages)} of its collision meshes not found "
                    "(add package_dirs: [FOLDER] to the spec or set ROS_PACKAGE_PATH)",
                    file=self.spec.file,
                )
            try:
                return pin.buildGeomFromUrdf(
                    self.model, str(d.urdf_path), pin.GeometryType.COLLISION, package_dirs=[str(p) for p in d.package_dirs]
                )
            except Exception as e:  # Pinocchio/coal report missing meshes as ValueError or RuntimeError
                raise UrdfError(d.source, f"cannot load its collision geometry: {e}", file=self.spec.file) from None

        return self.cached("collision_geometry", load)

    def contact_model(self) -> ContactModel | None:
        """The contact model of the arm against :attr:`environment` (None while it is empty), rebuilt when it changes.

        The robot's backend is told of each new one (the compiled kernel keeps its own copy).
        """
        env = self._environment
        # the object itself, not its id: a new environment may reuse a freed one's id
        if env is not self._contact_env or env.version != self._contact_version:
            if len(env):
                links = self.cached("contact.links", lambda: link_shapes(self.model, self.collision_geometry()))
                model: ContactModel | None = ContactModel(self.model, links, tuple(env), self.base)
            else:
                model = None
            self.engine.contacts_changed(model)
            self._contact, self._contact_env, self._contact_version = model, env, env.version
        return self._contact

    @property
    def sigma_offset(self) -> FloatArray:
        """σ [rad] this robot's adjusters sit off their command (``perturbed(sigma_offset=…)``; 0 otherwise)."""
        offset = np.zeros(self.nq)
        for p in self.perturbations:
            offset += perturbation_offset(p, self.joint_names)
        return offset

    @property
    def kernel(self) -> Any:
        """The compiled kernel's copy of the robot (:mod:`vsa_pin.native`), or None in pure Python."""
        return getattr(self.engine, "kernel", None)

    @property
    def has_continuous_joints(self) -> bool:
        """Whether a joint is continuous (its Pinocchio configuration is a (cos, sin) pair)."""
        return bool(self._cont_v.size)

    def cached(self, key: Any, compute: Any) -> Any:
        """A value derived from the model, computed once by ``compute()`` and kept under ``key``."""
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(
        cls, spec: Mapping[str, Any], base_dir: str | Path | None = None, native: bool | None = None
    ) -> VSARobot:
        """Build from a spec mapping; relative URDF paths are relative to ``base_dir`` (default: cwd)."""
        return cls(VSASpec.from_dict(spec, base_dir=base_dir), native=native)

    def __repr__(self) -> str:
        perturbed = ", perturbed" if self.perturbations else ""
        return f"VSARobot({self.spec.urdf!r}, joints={list(self.joint_names)}{perturbed})"

    def perturbed(
        self,
        mass_scale: float | Mapping[str, float] = 1.0,
        payload: Payload | Mapping[str, Any] | None = None,
        stiffness_scale: VectorLike = 1.0,
        motor_inertia_scale: VectorLike = 1.0,
        damping_scale: VectorLike | Mapping[str, VectorLike] = 1.0,
        sigma_offset: VectorLike = 0.0,
    ) -> VSARobot:
        """A new robot with model error; this one is left untouched (the true plant beside a nominal controller).

        Args:
            mass_scale: Link masses and inertias × this: a scalar, or ``{link: scale}`` (URDF link names).
            payload: A :class:`Payload` (or its fields as a mapping) added rigidly at a frame.
            stiffness_scale: Spring torques ψ × this, per joint or one for all (a pair's two springs, a stiffness
                motor's mechanism included: U and its derivatives scale with it).
            motor_inertia_scale: B × this, for every motor (the motors a ``pair:`` or ``stiffness_motor:`` block
                adds included): one value, one per joint (all its motors), one per motor (m, in the order of θ),
                or a mapping by joint name (all its motors) and motor name (``<joint>_sigma``, ``<joint>_a``,
                ``<joint>_b``: that motor alone, over its joint's entry).
            damping_scale: D_q and D_θ × this (as ``motor_inertia_scale``; a motor's name scales its D_θ alone),
                or ``{"link": s, "motor": s}`` for each (``"motor"`` may give one value per motor).
            sigma_offset: σ + this [rad]: the adjusters sit off what they are commanded.

        Links that the spec locks are changed before they are merged into the joint that carries them.
        """
        change = Perturbation(mass_scale, as_payload(payload), stiffness_scale, motor_inertia_scale, damping_scale, sigma_offset)
        out = VSARobot(self.spec, native=self._native, perturbations=(*self.perturbations, change))
        out.environment = Environment(self.environment)  # the same world, as it is now
        return out

    # ------------------------------------------------------------------ vectors
    @property
    def nq(self) -> int:
        """Number of elastic joints n (the length of q, q̄ and every per-joint vector)."""
        return len(self.joint_names)

    @property
    def nm(self) -> int:
        """Number of motors m ≥ n (the length of θ, θ̇, τ_m and every per-motor vector)."""
        return len(self.motor_names)

    @property
    def motor_names(self) -> tuple[str, ...]:
        """The motors in the order of θ: the joint's name for an ordinary joint; ``<joint>`` and ``<joint>_sigma``
        for a stiffness motor; ``<joint>_a`` and ``<joint>_b`` for a pair."""
        return self._layout.motor_names

    @property
    def actuator_kinds(self) -> tuple[str, ...]:
        """Per joint: ``"ordinary"`` (one motor, σ set and held), ``"stiffness_motor"`` or ``"pair"``."""
        return self._layout.kinds

    @property
    def stiffness_motors(self) -> NDArray[np.intp]:
        """The joints (indices) with a stiffness motor."""
        return np.array([i for i, k in enumerate(self._layout.kinds) if k == "stiffness_motor"], dtype=np.intp)

    @property
    def pairs(self) -> NDArray[np.intp]:
        """The joints (indices) driven by a two-motor pair."""
        return np.array([i for i, k in enumerate(self._layout.kinds) if k == "pair"], dtype=np.intp)

    @property
    def has_stiffness_motors(self) -> bool:
        """Whether a joint has a stiffness motor or a motor pair (m > n)."""
        return self._layout.has_stiffness_motors

    def motor_vector(self, value: VectorLike, name: str = "theta", *, fill: ArrayLike | None = None) -> FloatArray:
        """One entry per motor from a sequence, a scalar (broadcast) or a mapping by motor name.

        With one motor per joint it is :meth:`vector` (motor names are joint names). A mapping may leave motors
        out only when ``fill`` gives their values.
        """
        m = self.nm
        if m == self.nq:
            return self.vector(value, name, fill=fill)
        if type(value) is np.ndarray and value.shape == (m,) and value.dtype == np.float64:
            return value
        names = self.motor_names
        if isinstance(value, Mapping):
            out = np.array(np.broadcast_to(np.nan if fill is None else fill, (m,)), dtype=float)
            given = np.zeros(m, dtype=bool) if fill is None else np.ones(m, dtype=bool)
            index = self.cached("motor_index", lambda: {k: i for i, k in enumerate(names)})
            for key, v in value.items():
                i = index.get(key)
                if i is None:
                    raise VsaPinError(f"{name}: unknown motor '{key}'; motors are: {', '.join(names)}")
                out[i] = float(v)
                given[i] = True
                if not math.isfinite(out[i]):
                    raise VsaPinError(f"{name}: motor '{key}' must be a finite number (got {v!r})")
            missing = [names[i] for i in np.flatnonzero(~given)]
            if missing:
                raise VsaPinError(f"{name} gives no value for motors: {', '.join(missing)}")
            return out
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            return np.full(m, float(arr))
        if arr.shape != (m,):
            raise VsaPinError(f"{name} needs {m} values, one per motor ({', '.join(names)}); got shape {arr.shape}")
        return arr

    def vector(self, value: VectorLike, name: str = "q", *, fill: ArrayLike | None = None) -> FloatArray:
        """One entry per joint from a sequence, a scalar (broadcast) or a name-keyed mapping.

        A mapping may leave joints out only when ``fill`` gives their values.
        """
        n = self.nq
        if type(value) is np.ndarray and value.shape == (n,) and value.dtype == np.float64:
            return value  # the common case, kept cheap for the control loop
        if isinstance(value, Mapping):
            out = np.array(np.broadcast_to(np.nan if fill is None else fill, (n,)), dtype=float)
            given = np.zeros(n, dtype=bool) if fill is None else np.ones(n, dtype=bool)
            for key, v in value.items():
                i = self._index.get(key)
                if i is None:
                    raise UnknownJointError(str(key), self.joint_names, key=name)
                out[i] = float(v)
                given[i] = True
                if not math.isfinite(out[i]):
                    raise SpecError(f"must be a finite number (got {v!r})", joint=str(key), key=name)
            missing = [self.joint_names[i] for i in np.flatnonzero(~given)]
            if missing:
                raise SpecError(f"gives no value for joints: {', '.join(missing)}", key=name)
            return out
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            return np.full(n, float(arr))
        if arr.shape != (n,):
            raise VsaPinError(
                f"{name} needs {n} values, one per joint ({', '.join(self.joint_names)}); got shape {arr.shape}"
            )
        return arr

    def configuration(self, q: ArrayLike) -> FloatArray:
        """Pinocchio configuration for joint angles q [rad] (continuous joints → cos, sin)."""
        q = np.asarray(q, dtype=float)
        if self._cont_v.size == 0:
            return q
        out = np.empty(self.model.nq)
        out[self._rest_q] = q[self._rest_v]
        c = q[self._cont_v]
        out[self._cont_q] = np.cos(c)
        out[self._cont_q + 1] = np.sin(c)
        return out

    # ------------------------------------------------------------------ rigid-body dynamics
    def gravity(self, q: VectorLike) -> FloatArray:
        """Gravity torque g(q) [N m] of (53)."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.configuration(self.vector(q)))

    def gravity_jacobian(self, q: VectorLike) -> FloatArray:
        """∂g/∂q [N m/rad], symmetric (the Hessian of the gravity potential)."""
        return pin.computeGeneralizedGravityDerivatives(self.model, self.data, self.configuration(self.vector(q)))

    def gravity_potential(self, q: VectorLike) -> float:
        """Gravity potential V_g(q) [J], with ∂V_g/∂q = g(q)."""
        return float(pin.computePotentialEnergy(self.model, self.data, self.configuration(self.vector(q))))

    def mass_matrix(self, q: VectorLike) -> FloatArray:
        """Link inertia matrix M(q) [kg m^2] of (53), symmetric."""
        M = pin.crba(self.model, self.data, self.configuration(self.vector(q)))
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, q: VectorLike, dq: VectorLike) -> FloatArray:
        """C(q, q̇) q̇ + g(q) [N m] of (53)."""
        return pin.nonLinearEffects(
            self.model, self.data, self.configuration(self.vector(q)), self.vector(dq, "dq")
        )

    def link_acceleration(self, q: FloatArray, dq: FloatArray, tau: FloatArray) -> FloatArray:
        """q̈ [rad/s^2] solving M q̈ + C q̇ + g = τ (ABA; float arrays, no checks)."""
        return pin.aba(self.model, self.data, self.configuration(q), dq, tau)

    def end_stop_torque(self, q: FloatArray, dq: FloatArray) -> FloatArray:
        """τ [N m] of the end stops: −max(0, k δ + d δ̇) past the upper limit by δ, +max(0, k δ − d q̇) below the lower."""
        return stop_torque(q, dq, self.lower_limit, self.upper_limit, self.end_stop_stiffness, self.end_stop_damping)

    def motor_stop_potential(self, theta: ArrayLike) -> FloatArray:
        """Σ ½ k δ² [J] of the motors' range stops (δ how far a motor is past its ``range``), per row of θ (m)."""
        return np.asarray(self._layout.stop_potential(np.asarray(theta, dtype=float)))

    def end_stop_potential(self, q: FloatArray) -> float:
        """Σ ½ k δ² [J] of the end stops' springs, δ how far q is past a limit."""
        return float(stop_potential(q, self.lower_limit, self.upper_limit, self.end_stop_stiffness))

    def kinetic_energy(self, q: VectorLike, dq: VectorLike) -> float:
        """Link kinetic energy ½ q̇ᵀ M(q) q̇ [J]."""
        return float(
            pin.computeKineticEnergy(
                self.model, self.data, self.configuration(self.vector(q)), self.vector(dq, "dq")
            )
        )

    # ------------------------------------------------------------------ springs
    @property
    def sigma(self) -> FloatArray:
        """Stiffness-adjuster positions σ [rad] per joint; set with a vector or a mapping."""
        return self._sigma

    @sigma.setter
    def sigma(self, value: VectorLike) -> None:
        sigma = self.springs.check_sigma(self.vector(value, "sigma", fill=self._sigma))
        if self.stiffness_joints.size:
            moved = [self.joint_names[i] for i in self.stiffness_joints if sigma[i] != self._sigma[i]]
            if moved:
                raise VsaPinError(
                    f"sigma of joint {', '.join(repr(n) for n in moved)} cannot be set: a stiffness motor or a motor "
                    "pair sets it, so the motor must move there (give the controller a stiffness target, sigma_des=, "
                    "or start the plant with the motors there); set sigma only on the joints without one"
                )
        self._bank = self.springs.prepare(sigma)
        self._sigma = _frozen(sigma)
        self.engine.springs_changed(self._bank)

    @contextlib.contextmanager
    def at_sigma(self, sigma: VectorLike) -> Iterator[VSARobot]:
        """Within the block the robot's σ [rad] is ``sigma``; the previous σ is restored after."""
        saved = self._sigma
        if np.array_equal(self.vector(sigma, "sigma", fill=saved), saved):  # already there: nothing to prepare or restore
            yield self
            return
        self.sigma = sigma
        try:
            yield self
        finally:
            self.sigma = saved

    def spring_bank(self, sigma: VectorLike | None = None) -> PreparedBank:
        """The springs prepared at σ (default ``robot.sigma``, prepared once)."""
        if sigma is None:
            return self._bank
        return self.springs.prepare(self.vector(sigma, "sigma"))

    def spring_torque(self, phi: VectorLike, sigma: VectorLike | None = None) -> FloatArray:
        """τ = ψ(φ, σ) [N m] for deflections φ = θ − q [rad] (55)."""
        return self.spring_bank(sigma).torque(self.vector(phi, "phi"))

    def spring_stiffness(self, phi: VectorLike, sigma: VectorLike | None = None) -> FloatArray:
        """∂ψ/∂φ [N m/rad] at deflections φ [rad]."""
        return self.spring_bank(sigma).stiffness(self.vector(phi, "phi"))

    def spring_potential(self, phi: VectorLike, sigma: VectorLike | None = None) -> FloatArray:
        """V_ψ(φ, σ) [J] per joint, zero at φ = 0."""
        return self.spring_bank(sigma).potential(self.vector(phi, "phi"))

    def deflection_for(self, tau: VectorLike, sigma: VectorLike | None = None) -> FloatArray:
        """The deflection φ [rad] with ψ(φ, σ) = τ [N m], per joint (ψ is strictly increasing).

        ``tau`` may also be a (samples, n) array: one row of deflections per row of torques.
        """
        bank = self.spring_bank(sigma)
        tau = self.vector(tau, "tau") if isinstance(tau, Mapping) or np.ndim(tau) != 2 else np.asarray(tau, dtype=float)
        if tau.shape[-1] != self.nq:
            raise VsaPinError(f"tau needs {self.nq} values per row (got shape {tau.shape})")
        loaded = np.abs(tau) > 1e-12 if tau.ndim == 1 else np.any(np.abs(tau) > 1e-12, axis=0)
        for i in np.flatnonzero(self._passive & loaded):
            worst = float(tau[i] if tau.ndim == 1 else tau[np.argmax(np.abs(tau[:, i])), i])
            raise ConvergenceError(
                f"joint '{self.joint_names[i]}' is passive: no motor position holds it against {worst:.4g} N m"
            )
        lo = np.broadcast_to(-np.asarray(self.max_deflection), tau.shape).copy()
        hi = np.broadcast_to(np.asarray(self.max_deflection), tau.shape).copy()
        for _ in range(60):  # widen the bracket until it holds the root
            t_lo, t_hi = bank.torque(lo), bank.torque(hi)
            out = (t_lo > tau) | (t_hi < tau)
            if not out.any():
                break
            lo = np.where(t_lo > tau, 2 * lo, lo)
            hi = np.where(t_hi < tau, 2 * hi, hi)
        else:
            raise ConvergenceError("no spring deflection produces the requested torque")
        zero = np.zeros_like(tau)
        k0 = bank.stiffness(zero)
        phi = np.clip(np.divide(tau, k0, out=zero.copy(), where=k0 > 0), lo, hi)
        scale = 1e-12 * (1.0 + np.max(np.abs(tau)))
        for _ in range(100):  # safeguarded Newton (passive joints: no torque asked, φ = 0)
            r = bank.torque(phi) - tau
            if np.max(np.abs(r)) <= scale:
                return phi
            k = bank.stiffness(phi)
            lo = np.where(r < 0, phi, lo)
            hi = np.where(r > 0, phi, hi)
            step = phi - np.divide(r, k, out=zero.copy(), where=k > 0)
            inside = (step > lo) & (step < hi)
            phi = np.where(inside, step, 0.5 * (lo + hi))
        return phi

    def motor_position_for(self, q: VectorLike, sigma: VectorLike | None = None) -> FloatArray:
        """θ [rad] holding the links statically at q: ψ(θ − q, σ) = g(q), the inverse of q̄ (61).

        ``q`` may also be a (samples, n) array: one row of motor positions per row.
        """
        if not isinstance(q, Mapping) and np.ndim(q) == 2:
            rows = np.asarray(q, dtype=float)
            return rows + self.deflection_for(np.array([self.gravity(r) for r in rows]).reshape(rows.shape), sigma)
        q = self.vector(q)
        return q + self.deflection_for(self.gravity(q), sigma)

    def sample_configurations(self, n: int, rng: np.random.Generator) -> FloatArray:
        """``n`` joint configurations [rad] drawn uniformly over the joint limits (±π where unlimited)."""
        lo, hi = self.sampling_range()
        return lo + (hi - lo) * rng.random((n, self.nq))

    def default_pose(self) -> FloatArray:
        """A pose away from the limits [rad]: 0 clipped 0.05 inside each range; the Panda's 'ready' pose on a Panda.

        The target of ``vsa-pin simulate`` and of a :class:`~vsa_pin.Scenario` that gives none.
        """
        lo, hi = self.sampling_range()
        q = np.clip(0.0, lo, hi)
        if self.joint_names[:7] == tuple(f"panda_joint{i}" for i in range(1, 8)):
            q = np.concatenate([[0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8], q[7:]])
        return np.clip(q, lo + 0.05, hi - 0.05)

    def sampling_range(self) -> tuple[FloatArray, FloatArray]:
        """Joint limits [rad or m], with ±π in place of an unlimited (continuous) joint's ±inf."""
        lo = np.where(np.isfinite(self.lower_limit), self.lower_limit, -math.pi)
        hi = np.where(np.isfinite(self.upper_limit), self.upper_limit, math.pi)
        return lo, hi

    # ------------------------------------------------------------------ the elastic potential U(θ, q), m motors
    def _rows(self, theta: Any, q: Any) -> tuple[FloatArray, FloatArray]:
        if np.ndim(theta) == 2 or np.ndim(q) == 2:
            return np.asarray(theta, dtype=float), np.asarray(q, dtype=float)
        return self.motor_vector(theta, "theta"), self.vector(q, "q")

    def _motor_rows(self, theta: VectorLike) -> FloatArray:
        """θ as m entries, or a (samples, m) array of rows."""
        if not isinstance(theta, Mapping) and np.ndim(theta) == 2:
            return np.asarray(theta, dtype=float)
        return self.motor_vector(theta, "theta")

    def elastic_potential(self, theta: VectorLike, q: VectorLike) -> Any:
        """U(θ, q) [J], the springs' potential (with a stiffness motor's preload P(σ); a float, or one per row)."""
        th, qq = self._rows(theta, q)
        return self._elastic.potential(th, qq, self._bank)

    def elastic_link_torque(self, theta: VectorLike, q: VectorLike) -> FloatArray:
        """τ_s = −∂U/∂q [N m] (n): what the springs apply to the links (ψ(θ − q, σ) for one motor per joint)."""
        th, qq = self._rows(theta, q)
        if not self.stiffness_joints.size:
            return self._bank.torque(th - qq)
        return self._elastic.link_torque(th, qq, self._bank)

    def elastic_motor_torque(self, theta: VectorLike, q: VectorLike) -> FloatArray:
        """∂U/∂θ [N m] (m): the torque the springs demand of each motor (ψ(θ − q, σ) for one motor per joint)."""
        th, qq = self._rows(theta, q)
        if not self.stiffness_joints.size:
            return self._bank.torque(th - qq)
        return self._elastic.motor_torque(th, qq, self._bank)

    def joint_stiffness(self, theta: VectorLike, q: VectorLike) -> FloatArray:
        """K = ∂²U/∂q² [N m/rad] (n; the matrix is diagonal): the joint stiffness at the link."""
        th, qq = self._rows(theta, q)
        if not self.stiffness_joints.size:
            return self._bank.stiffness(th - qq)
        return self._elastic.joint_stiffness(th, qq, self._bank)

    def elastic_coupling(self, theta: VectorLike, q: VectorLike) -> FloatArray:
        """∂²U/∂q∂θ [N m/rad], n × m (−diag ∂ψ/∂φ for one motor per joint)."""
        return self._elastic.coupling(self.motor_vector(theta, "theta"), self.vector(q), self._bank)

    def motor_stiffness(self, theta: VectorLike, q: VectorLike) -> FloatArray:
        """∂²U/∂θ² [N m/rad], m × m, block diagonal (diag ∂ψ/∂φ for one motor per joint)."""
        return self._elastic.motor_stiffness(self.motor_vector(theta, "theta"), self.vector(q), self._bank)

    @property
    def stiffness_map(self) -> FloatArray:
        """∂s/∂θ, the constant (m − n) × m matrix of the stiffness coordinates (a 1, or ½ and −½ for a pair)."""
        out = self._layout.stiffness_map.copy()
        out.flags.writeable = False
        return out

    def stiffness_coordinates(self, theta: VectorLike) -> FloatArray:
        """s(θ) [rad] (m − n, or rows): the stiffness motors' positions and the pairs' half differences (θ_a − θ_b)/2."""
        th = self._motor_rows(theta)
        return np.asarray(th @ self._layout.stiffness_map.T)

    def position_coordinates(self, theta: VectorLike) -> FloatArray:
        """The position coordinate per joint [rad] (n, or rows): θ, the position motor, or the pair's mean."""
        th = self._motor_rows(theta)
        if not self.stiffness_joints.size:
            return th
        return np.asarray(th @ self._layout.position_map.T)

    def joint_sigma(self, theta: VectorLike) -> FloatArray:
        """σ [rad] per joint (n, or rows) at motor positions θ: the set σ of an ordinary joint, s(θ) on the others."""
        th = self._motor_rows(theta)
        out = np.array(np.broadcast_to(self._sigma, th.shape[:-1] + (self.nq,)), dtype=float)
        if self.stiffness_joints.size:
            out[..., self.stiffness_joints] = th @ self._layout.stiffness_map.T
        return out

    def motors_for(self, q: VectorLike, s: VectorLike | None = None) -> FloatArray:
        """θ [rad] (m) holding the links at rest at q with stiffness coordinates s (default: the initial σ):
        −∂U/∂q(θ, q) = g(q), the inverse of q̄ (61) (:meth:`motor_position_for` for one motor per joint)."""
        if not self.stiffness_joints.size:
            return self.motor_position_for(q)
        q = self.vector(q)
        sigma = np.array(self._sigma)
        if s is not None:
            s = np.asarray(s, dtype=float).reshape(-1)
            if s.shape != (self.stiffness_joints.size,):
                names = ", ".join(self.joint_names[i] for i in self.stiffness_joints)
                raise VsaPinError(f"s needs {self.stiffness_joints.size} values, one per stiffness coordinate ({names}); got {s.size}")
            sigma[self.stiffness_joints] = s
        phi = self.deflection_for(self.gravity(q), sigma)  # the joint springs ψ(φ, σ) are the link torques at θ ± σ
        out = np.empty(self.nm)
        first = self._layout.first_motor
        for i, kind in enumerate(self._layout.kinds):
            f = int(first[i])
            if kind == "ordinary":
                out[f] = q[i] + phi[i]
            elif kind == "stiffness_motor":
                out[f], out[f + 1] = q[i] + phi[i], sigma[i]
            else:
                out[f], out[f + 1] = q[i] + phi[i] + sigma[i], q[i] + phi[i] - sigma[i]
        return out

    # ------------------------------------------------------------------ energy and checks
    def potential_energy(self, q: VectorLike, theta: VectorLike, sigma: VectorLike | None = None) -> float:
        """U(θ, q) = V_ψ(θ − q, σ) + V_g(q) [J] of (59) (the general U(θ, q) + V_g(q) with m motors)."""
        q = self.vector(q)
        if self.stiffness_joints.size:
            if sigma is not None:
                raise VsaPinError("potential_energy(sigma=) is for robots whose sigma is a parameter: with stiffness "
                                  "motors or pairs σ is part of θ")
            return float(self.elastic_potential(theta, q)) + self.gravity_potential(q)
        return float(np.sum(self.spring_potential(self.vector(theta, "theta") - q, sigma))) + self.gravity_potential(q)

    def check_conditions(self, **options: Any) -> ConditionReport:
        """Estimate α₁…α₄ of (7), (8) over the joint range; see :func:`vsa_pin.conditions.check_conditions`."""
        from .conditions import check_conditions

        return check_conditions(self, **options)


def load_robot(path: str | Path, native: bool | None = None) -> VSARobot:
    """Load a VSA robot from a YAML spec file (see ``docs/spec.md``); ``native`` as in :class:`VSARobot`."""
    return VSARobot(load_spec(path), native=native)
