"""The motors of each joint and the elastic potential U(θ, q) they act through (the general VIA model).

θ ∈ Rᵐ, m ≥ n, ordered by joint (Pinocchio's order), each joint's motors consecutive:

* an ordinary joint (today's kinds, ``motor: false`` and passive springs included): one motor named as the
  joint; U_j = V_ψ(θ_j − q_j; σ_j), σ_j a parameter that is set and held;
* ``stiffness_motor:``: the position motor θ (named as the joint) and the stiffness motor ``<joint>_sigma``
  whose position IS σ; U_j = (k/a)[cosh(a(φ + σ)) + cosh(a(φ − σ)) − 2] = V_ψ(φ; σ) + P(σ), φ = θ − q,
  P(σ) = 2k(cosh aσ − 1)/a (the antagonistic family, the only one allowed);
* ``pair:``: motors ``<joint>_a`` and ``<joint>_b``, each pulling through one spring of the joint's family:
  U_j = Ψ_a(θ_a − q) + Ψ_b(θ_b − q) (exponential: Ψ = (k/a)(cosh aφ − 1) for both; tension: k max(φ_a, 0)³/3
  and k max(−φ_b, 0)³/3).

Each two-motor joint is written as two strands φ_s = c_s · θ_j − q_j (s = a, b; c_s a 2-vector over the joint's
two motors): a stiffness motor has c_a = (1, 1), c_b = (1, −1); a pair c_a = (1, 0), c_b = (0, 1). Then, with
ψ_s, k_s, Ψ_s each strand's torque, stiffness and potential,

    U_j = Σ Ψ_s,  ∂U/∂q_j = −Σ ψ_s,  ∂U/∂θ_j = Σ ψ_s c_s,  ∂²U/∂q_j² = Σ k_s,
    ∂²U/∂q_j∂θ_j = −Σ k_s c_s,  ∂²U/∂θ_j² = Σ k_s c_s c_sᵀ.

Stiffness coordinates s(θ) ∈ R^{m−n}, one per pair or stiffness-motor joint in joint order: the stiffness motor's
position, or the pair's half difference (θ_a − θ_b)/2; the position coordinate is θ, or the pair's mean.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import SpecError
from .springs.tension import tendon
from .stops import stop_potential, stop_torque

__all__ = ["ActuatorLayout", "ElasticModel", "motor_names_of"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


def motor_names_of(joints: Sequence[Any]) -> tuple[str, ...]:
    """The motor names in the order of θ: the joint's name; ``<joint>``, ``<joint>_sigma`` for a stiffness motor;
    ``<joint>_a``, ``<joint>_b`` for a pair."""
    out: list[str] = []
    for j in joints:
        kind = j.kind
        if kind == "stiffness_motor":
            out += [j.name, f"{j.name}_sigma"]
        elif kind == "pair":
            out += [f"{j.name}_a", f"{j.name}_b"]
        else:
            out.append(j.name)
    return tuple(out)


class ActuatorLayout:
    """Which motors drive which joint, and the per-motor drive values (m-vectors).

    Args:
        joints: The :class:`~vsa_pin.model.spec.JointSpec` of each joint, in order.
        effort: The URDF's effort limit per joint [N m] (for ``max_motor_torque: urdf``), ≤ 0 where it has none.

    Raises:
        SpecError: a motor name collides with a joint's name (naming both).
    """

    def __init__(self, joints: Sequence[Any], effort: Sequence[float]) -> None:
        self.joint_names = tuple(j.name for j in joints)
        self.kinds = tuple(j.kind for j in joints)
        self.motor_names = motor_names_of(joints)
        joint_set = set(self.joint_names)
        owner: list[int] = []
        for i, j in enumerate(joints):
            owner += [i] * (1 if j.kind == "ordinary" else 2)
        for name, i in zip(self.motor_names, owner):
            if name in joint_set and name != self.joint_names[i]:
                raise SpecError(
                    f"its motor '{name}' has the name of joint '{name}'; motor names must differ from other joints' "
                    "names: rename the joint", joint=self.joint_names[i],
                )
            if "." in name:
                raise SpecError(f"its motor name '{name}' contains '.' (dotted names are sweep and CLI paths)",
                                joint=self.joint_names[i])
        self.motor_joint: IntArray = np.array(owner, dtype=np.intp)
        first = np.searchsorted(self.motor_joint, np.arange(len(joints)))
        self.first_motor: IntArray = np.asarray(first, dtype=np.intp)
        self.stiffness_joints: IntArray = np.array([i for i, k in enumerate(self.kinds) if k != "ordinary"], dtype=np.intp)
        m, n = len(self.motor_names), len(joints)
        inertia, damping, limit, friction, lower, upper, k_stop, d_stop, actuated, speed, hold = ([] for _ in range(11))
        for i, j in enumerate(joints):
            urdf = float(effort[i]) if float(effort[i]) > 0 else math.inf

            def torque(v: Any) -> float:
                return urdf if v == "urdf" else float(v)

            def joint_motor(driven: bool, j: Any = j) -> None:  # a motor with the joint's own values, no range
                inertia.append(j.motor_inertia)
                damping.append(j.motor_damping)
                limit.append(torque(j.max_motor_torque))
                speed.append(j.max_motor_speed)
                friction.append(j.motor_friction)
                hold.append(j.holding_torque)
                lower.append(-math.inf)
                upper.append(math.inf)
                k_stop.append(0.0)
                d_stop.append(0.0)
                actuated.append(driven)

            if j.kind == "ordinary":
                joint_motor(bool(j.motor))
                continue
            b = j.actuator
            if j.kind == "stiffness_motor":  # the position motor takes the joint's own values
                joint_motor(True)
            for c in range(b.motors):
                inertia.append(b.motor_inertia[c])
                damping.append(b.motor_damping[c])
                limit.append(torque(b.max_motor_torque[c]))
                speed.append(b.max_motor_speed[c] if b.max_motor_speed else math.inf)
                friction.append(b.motor_friction[c])
                hold.append(b.holding_torque[c] if b.holding_torque else 0.0)
                lo, hi = b.range[c]
                lower.append(lo)
                upper.append(hi)
                bounded = math.isfinite(lo) or math.isfinite(hi)
                k_stop.append(b.stops[c][0] if bounded else 0.0)
                d_stop.append(b.stops[c][1] if bounded else 0.0)
                actuated.append(True)
        self.motor_inertia = np.array(inertia, dtype=float)
        self.motor_damping = np.array(damping, dtype=float)
        self.max_motor_torque = np.array(limit, dtype=float)
        self.max_motor_speed = np.array(speed, dtype=float)
        for k in np.flatnonzero(np.isfinite(self.max_motor_speed) & ~np.isfinite(self.max_motor_torque)):
            raise SpecError(  # 'max_motor_torque: urdf' where the URDF gives no effort limit
                f"{self.max_motor_speed[k]:g} rad/s needs a finite max_motor_torque (the drive's torque-speed line falls "
                "from the stall torque at rest to 0 at max_motor_speed); the URDF gives joint "
                f"'{self.joint_names[owner[k]]}' no effort limit: give max_motor_torque",
                joint=self.joint_names[owner[k]], key="max_motor_speed",
            )
        self.motor_friction = np.array(friction, dtype=float)
        self.holding_torque = np.array(hold, dtype=float)
        self.motor_lower = np.array(lower, dtype=float)
        self.motor_upper = np.array(upper, dtype=float)
        self.motor_stop_stiffness = np.array(k_stop, dtype=float)
        self.motor_stop_damping = np.array(d_stop, dtype=float)
        self.actuated = np.array(actuated, dtype=bool)
        # stiffness coordinates s = S θ and position coordinates p = P θ (constant matrices)
        S = np.zeros((len(self.stiffness_joints), m))
        P = np.zeros((n, m))
        lo_s, hi_s = [], []
        for r, i in enumerate(self.stiffness_joints):
            f = int(self.first_motor[i])
            if self.kinds[i] == "stiffness_motor":
                S[r, f + 1] = 1.0
            else:
                S[r, f], S[r, f + 1] = 0.5, -0.5
            lo, hi = joints[i].actuator.sigma_range()
            if self.kinds[i] == "pair":  # each strand's deflection θ_a,b − q = φ ± s stays within max_deflection, so |s| does
                d = float(joints[i].max_deflection)
                lo, hi = max(lo, -d), min(hi, d)
            lo_s.append(lo)
            hi_s.append(hi)
        for i, kind in enumerate(self.kinds):
            f = int(self.first_motor[i])
            if kind == "pair":
                P[i, f], P[i, f + 1] = 0.5, 0.5
            else:
                P[i, f] = 1.0
        self.stiffness_map = S
        self.position_map = P
        self.stiffness_lower = np.array(lo_s, dtype=float)
        self.stiffness_upper = np.array(hi_s, dtype=float)

    @property
    def nm(self) -> int:
        """The number of motors m."""
        return len(self.motor_names)

    @property
    def has_stiffness_motors(self) -> bool:
        """Whether a joint has a stiffness motor or a motor pair (m > n)."""
        return bool(self.stiffness_joints.size)

    def stop_torque(self, theta: FloatArray, dtheta: FloatArray) -> FloatArray:
        """τ [N m] of the motors' range stops (:func:`~vsa_pin.model.stops.stop_torque`)."""
        return stop_torque(theta, dtheta, self.motor_lower, self.motor_upper, self.motor_stop_stiffness, self.motor_stop_damping)

    def stop_potential(self, theta: FloatArray) -> FloatArray:
        """Σ ½ k δ² [J] of the range stops' springs (δ how far a motor is past its range), per row of ``theta``."""
        return stop_potential(theta, self.motor_lower, self.motor_upper, self.motor_stop_stiffness)


class ElasticModel:
    """U(θ, q) and its derivatives, vectorised over joints (see the module doc).

    The ordinary joints are evaluated by the robot's spring bank at their σ (passed to each method as ``bank``,
    a :class:`~vsa_pin.model.springs.PreparedBank` over all n joints); the pair and stiffness-motor joints by
    closed forms here. Methods accept one sample (θ (m,), q (n,)) or rows ((samples, m), (samples, n)), except
    the matrices :meth:`coupling` and :meth:`motor_stiffness` (one sample).
    """

    def __init__(self, layout: ActuatorLayout, joints: Sequence[Any]) -> None:
        self.layout = layout
        self.n = len(joints)
        self.m = layout.nm
        v = layout.stiffness_joints
        self.via = v
        self.ordinary: IntArray = np.array([i for i, k in enumerate(layout.kinds) if k == "ordinary"], dtype=np.intp)
        self.pos: IntArray = layout.first_motor.copy()  # each joint's first motor: the one an ordinary spring reads
        self.i1: IntArray = layout.first_motor[v]
        self.i2: IntArray = layout.first_motor[v] + 1
        pair = np.array([layout.kinds[i] == "pair" for i in v], dtype=bool)
        self.ca = np.where(pair[:, None], [[1.0, 0.0]], [[1.0, 1.0]]) if v.size else np.zeros((0, 2))
        self.cb = np.where(pair[:, None], [[0.0, 1.0]], [[1.0, -1.0]]) if v.size else np.zeros((0, 2))
        springs = [joints[i].spring for i in v]
        self.tension = np.array([s.kind == "tension" for s in springs], dtype=bool)
        self.k = np.array([getattr(s, "torque_scale", getattr(s, "stiffness_value", 0.0)) for s in springs], dtype=float)
        self.a = np.array([getattr(s, "rate", 1.0) for s in springs], dtype=float)

    # ------------------------------------------------------------------ strands
    def _strands(self, theta: FloatArray, q: FloatArray) -> tuple[tuple[FloatArray, ...], tuple[FloatArray, ...]]:
        """(ψ, k, Ψ) of strand a and of strand b for each pair / stiffness-motor joint."""
        t1, t2 = theta[..., self.i1], theta[..., self.i2]
        qv = q[..., self.via]
        phi_a = self.ca[:, 0] * t1 + self.ca[:, 1] * t2 - qv
        phi_b = self.cb[:, 0] * t1 + self.cb[:, 1] * t2 - qv
        return self._strand(phi_a, 1.0), self._strand(phi_b, -1.0)

    def _strand(self, phi: FloatArray, sign: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        k, a = self.k, self.a
        if not self.tension.any():
            x = a * phi
            return k * np.sinh(x), k * a * np.cosh(x), k / a * (np.cosh(x) - 1.0)
        x = a * np.where(self.tension, 0.0, phi)
        t = tendon(k, phi, sign)
        return (
            np.where(self.tension, t[0], k * np.sinh(x)),
            np.where(self.tension, t[1], k * a * np.cosh(x)),
            np.where(self.tension, t[3], k / a * (np.cosh(x) - 1.0)),
        )

    def _phi(self, theta: FloatArray, q: FloatArray) -> FloatArray:
        """θ_first − q per joint: the ordinary springs' deflections (meaningless on the other joints)."""
        return theta[..., self.pos] - q

    # ------------------------------------------------------------------ U and its derivatives
    def potential(self, theta: FloatArray, q: FloatArray, bank: Any) -> Any:
        """U(θ, q) [J] (a float, or one per row)."""
        per_joint = bank.potential(self._phi(theta, q))
        if self.via.size:
            a, b = self._strands(theta, q)
            per_joint = np.array(per_joint, dtype=float)
            per_joint[..., self.via] = a[2] + b[2]
        total = np.sum(per_joint, axis=-1)
        return float(total) if np.ndim(total) == 0 else total

    def link_torque(self, theta: FloatArray, q: FloatArray, bank: Any) -> FloatArray:
        """τ_s = −∂U/∂q [N m] (n per row): what the springs apply to the links."""
        return self.evaluate(theta, q, bank)[0]

    def motor_torque(self, theta: FloatArray, q: FloatArray, bank: Any) -> FloatArray:
        """∂U/∂θ [N m] (m per row): the torque the springs demand of each motor."""
        return self.evaluate(theta, q, bank)[1]

    def evaluate(self, theta: FloatArray, q: FloatArray, bank: Any) -> tuple[FloatArray, FloatArray]:
        """(−∂U/∂q (n), ∂U/∂θ (m)) [N m] in one pass: the plant's hot path."""
        tau = bank.torque(self._phi(theta, q))
        link = np.array(tau, dtype=float)
        motor = np.zeros(np.shape(theta))
        motor[..., self.pos[self.ordinary]] = tau[..., self.ordinary]
        if self.via.size:
            a, b = self._strands(theta, q)
            link[..., self.via] = a[0] + b[0]
            motor[..., self.i1] = a[0] * self.ca[:, 0] + b[0] * self.cb[:, 0]
            motor[..., self.i2] = a[0] * self.ca[:, 1] + b[0] * self.cb[:, 1]
        return link, motor

    def joint_stiffness(self, theta: FloatArray, q: FloatArray, bank: Any) -> FloatArray:
        """K = ∂²U/∂q² [N m/rad] (n per row; the matrix is diagonal)."""
        out = np.array(bank.stiffness(self._phi(theta, q)), dtype=float)
        if self.via.size:
            a, b = self._strands(theta, q)
            out[..., self.via] = a[1] + b[1]
        return out

    def coupling(self, theta: FloatArray, q: FloatArray, bank: Any) -> FloatArray:
        """∂²U/∂q∂θ [N m/rad], n × m: −k on an ordinary joint's motor, −Σ k_s c_s on a two-motor joint's."""
        out = np.zeros((self.n, self.m))
        k = bank.stiffness(self._phi(theta, q))
        o = self.ordinary
        out[o, self.pos[o]] = -k[o]
        if self.via.size:
            a, b = self._strands(theta, q)
            out[self.via, self.i1] = -(a[1] * self.ca[:, 0] + b[1] * self.cb[:, 0])
            out[self.via, self.i2] = -(a[1] * self.ca[:, 1] + b[1] * self.cb[:, 1])
        return out

    def motor_stiffness(self, theta: FloatArray, q: FloatArray, bank: Any) -> FloatArray:
        """∂²U/∂θ² [N m/rad], m × m, block diagonal: k on an ordinary motor, Σ k_s c_s c_sᵀ on a joint's two motors."""
        out = np.zeros((self.m, self.m))
        k = bank.stiffness(self._phi(theta, q))
        o = self.ordinary
        out[self.pos[o], self.pos[o]] = k[o]
        if self.via.size:
            a, b = self._strands(theta, q)
            for r in range(2):
                for c in range(2):
                    rows, cols = (self.i1, self.i2)[r], (self.i1, self.i2)[c]
                    out[rows, cols] = a[1] * self.ca[:, r] * self.ca[:, c] + b[1] * self.cb[:, r] * self.cb[:, c]
        return out
