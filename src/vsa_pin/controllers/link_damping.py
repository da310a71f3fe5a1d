"""Damping of the link motion for (66) or the Cartesian controller, keeping every static equilibrium.

The paper's outlook asks for damping on the link side, where the joint spring leaves the
links lightly damped at low gains. ``LinkSideDamping(inner, D_L)`` follows the
elastic-structure-preserving idea (Keppler, Ott, Albu-Schäffer and coworkers): it changes
the motor coordinate so that the closed loop *is* a flexible-joint robot with a damper
D_L on each link, and runs the inner controller on that robot.

**The new motor coordinate.** Define η by ψ(η − q) = ψ(θ − q) + D_L q̇. Then the link
equation (53) reads

    M q̈ + C q̇ + g = ψ(θ − q) − D_q q̇ + τ_ext = ψ(η − q) − (D_q + D_L) q̇ + τ_ext,

a link with the extra damper D_L hanging on a spring to a "motor" at η. At rest (q̇ = 0),
η = θ.

**The motor law.** The inner controller commands that virtual motor: u = u_inner(η, η̇).
The virtual motor is given a motor's dynamics, B_η η̈ + ψ(η − q) + D_θ η̇ = u (B_η = B by
default). The
real motor must keep θ where the definition of η puts it, θ = q + ψ⁻¹(ψ(η − q) − D_L q̇),
so it is commanded τ_m = B θ̈ + ψ(θ − q) + D_θ θ̇. Here θ̈ is that relation differentiated
twice, with η̈ from the virtual motor, ψ'' in closed form (:meth:`~vsa_pin.springs.PreparedBank.curvature`)
and q̈ and q⃛ from the link model (Pinocchio's ABA and its derivatives). These derivatives are
why the law reads q, q̇, θ and θ̇.

**One cycle** is :meth:`LinkSideDamping.virtual_motor` (η, η̇ from the measurements), the inner
controller at η, then :meth:`LinkSideDamping.motor_torque` (τ_m for its command). The compiled
kernel repeats the two steps operation for operation (``cpp/link_damping.hpp``), with q⃛ from the
Newton–Euler jerk recursion instead of Pinocchio's ABA derivatives (``cpp/jerk.cpp``).

**Why the closed loop stays passive.** In the coordinates (q, q̇, η, η̇) the closed loop is
exactly the plant (53)–(54) with link damping D_q + D_L, under the inner controller. The
inner controller's energy function V(q, q̇, η, η̇) (V of (28) for (66), with η for θ) is
therefore still one. Its rate is V̇ = −q̇ᵀ(D_q + D_L)q̇ − η̇ᵀ(D_θ + K_D)η̇ + q̇ᵀτ_ext. That is
passive from τ_ext to q̇, and with no input it never rises, for any D_L ⪰ 0. The rests are
those of the inner controller, because η = θ there and the extra terms vanish at rest.
The argument holds for the model the controller is built on. Under model error, torque
limits or sensor noise, the realisation θ = Θ(η, q, q̇) holds only approximately.

**The sampled-data limit.** The law reads q̇ once a control period T and holds its command
(zero-order hold), so the damper it adds acts on the link inertia M(q) (53) as a held force.
Over one period, on the links alone, that is v_{k+1} = (I − T M⁻¹ D_L) v_k: stable only while
every eigenvalue of T M⁻¹ D_L stays below 2, i.e. T λ_max(M⁻¹ D_L) < 2, or D_L < 2 m / T for a
scalar D_L on the lightest link inertia m (the smallest eigenvalue of M). On ``vsa_arm2`` at
Fig. 6's pose (m = 0.064 kg m²) at 1 kHz the bound is 129 N m s/rad: D_L = 100 settles after a
push, 130 no longer does, 200 diverges. :func:`~vsa_pin.simulate` warns
(:class:`~vsa_pin.SampledDataWarning`) where the start pose, or a pose sampled over the joint
range, passes it (:meth:`LinkSideDamping.sampled_data_number`).

The command is the motor torque τ_m itself, and the virtual motor's inertia B_η plays the torque
loop's role, so this controller refuses to wrap :class:`~vsa_pin.controllers.TorqueFeedback` (56); it
refuses a non-collocated inner controller (one that reads q or q̇, as (67)) too. On the compiled
backend the closed loop runs it in the kernel around the inner controller's law (q̈ by ABA, q⃛ by
an O(n) Newton–Euler jerk recursion, ψ'' in closed form); :meth:`LinkSideDamping.compute` is the
Python reference, with Pinocchio's ABA derivatives.
"""

from __future__ import annotations

import warnings
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..backends import LoopLaw
from ..exceptions import ConvergenceError, SampledDataWarning, VsaPinError
from .base import Controller, FloatArray, Gain, Measurements, one_motor_per_joint
from .torque_feedback import TorqueFeedback

__all__ = ["LinkSideDamping", "SAMPLED_DATA_LIMIT"]

SAMPLED_DATA_LIMIT = 2.0
"""T λ_max(M⁻¹ D_L) at and past which the held damping destabilises the links (module doc)."""


class _Virtual:
    """The measurements the inner controller reads: the links as they are, the motor at η."""

    def __init__(self, t: float, q: FloatArray, dq: FloatArray, eta: FloatArray, deta: FloatArray) -> None:
        self.t, self.q, self.dq, self.theta, self.dtheta = t, q, dq, eta, deta


class _Operating(NamedTuple):
    """What :meth:`LinkSideDamping.motor_torque` needs of the state of the last :meth:`LinkSideDamping.virtual_motor` call:
    ψ, ψ', ψ'' at φ = θ − q, φ̇, q̈, q⃛, ψ, ψ', ψ'' at φ_e = η − q, φ̇_e, η̇ and θ̇ (SI units)."""

    tau: FloatArray
    k: FloatArray
    kk: FloatArray
    phi_dot: FloatArray
    ddq: FloatArray
    dddq: FloatArray
    tau_e: FloatArray
    k_e: FloatArray
    kk_e: FloatArray
    phi_e_dot: FloatArray
    deta: FloatArray
    dth: FloatArray


class LinkSideDamping(Controller):
    """Link damping D_L [N m s/rad] around (66) or the Cartesian controller, statics unchanged (module doc).

    Args:
        inner: The controller to damp (:class:`~vsa_pin.controllers.LinkSideController`,
            :class:`~vsa_pin.controllers.CartesianImpedanceController`, or any controller that
            reads θ and θ̇ only).
        damping: D_L, a scalar, one value per joint, a mapping or a symmetric matrix, ⪰ 0.
        motor_inertia: B_η [kg m²] of the virtual motor (default the real B; B/3 gives the
            inner controller the motor that the torque loop (56) with B_θ = B/3 would).

    Gains, targets and references are the inner controller's (``GainChange`` and
    ``TargetChange`` reach it).
    """

    equation = "link-side damping"

    def __init__(self, inner: Controller, damping: ArrayLike, motor_inertia: ArrayLike | None = None) -> None:
        if isinstance(inner, TorqueFeedback):
            raise VsaPinError(
                "LinkSideDamping does not wrap TorqueFeedback (56): its virtual motor's inertia plays the torque loop's "
                "role; wrap the inner controller and give motor_inertia=B_θ"
            )
        if not isinstance(inner, Controller) or isinstance(inner, LinkSideDamping):
            raise VsaPinError("LinkSideDamping wraps one controller (LinkSideController, CartesianImpedanceController, ...)")
        one_motor_per_joint(inner.robot, type(self).__name__)
        if not set(inner.reads) <= {"theta", "dtheta"}:
            raise VsaPinError(
                f"LinkSideDamping wraps a collocated controller, one that reads θ and θ̇ only (LinkSideController (66), "
                f"MotorPDController (65), CartesianImpedanceController); {type(inner).__name__} reads "
                f"{', '.join(inner.reads)}, and on the virtual motor its link feedback would not stay passive"
            )
        self.inner = inner
        self.robot = inner.robot
        self.damping = Gain(self.robot, damping, "damping")  # symmetric, ⪰ 0 (Gain checks)
        b = np.asarray(self.robot.motor_inertia, dtype=float)
        b_eta = b if motor_inertia is None else self.robot.vector(motor_inertia, "motor_inertia")
        if np.any((b > 0) & ~(b_eta > 0)) or not np.all(np.isfinite(b_eta)):
            raise VsaPinError("LinkSideDamping motor_inertia must be finite and > 0 on every actuated joint")
        self.inv_b_eta = np.where(b > 0, 1.0 / np.where(b_eta > 0, b_eta, 1.0), 0.0)
        self.data = self.robot.model.createData()
        self._sigma_at = self.robot.sigma
        self._at: _Operating | None = None

    # the inner controller's settings are this one's
    @property
    def kp(self) -> Any:  # type: ignore[override]
        return self.inner.kp

    @property
    def kd(self) -> Any:  # type: ignore[override]
        return self.inner.kd

    @property
    def q_des(self) -> FloatArray:  # type: ignore[override]
        return self.inner.q_des

    @property
    def reference(self) -> Any:  # type: ignore[override]
        return self.inner.reference

    def set_gains(self, kp: ArrayLike | None = None, kd: ArrayLike | None = None) -> None:
        self.inner.set_gains(kp, kd)

    def set_target(self, q_des: Any) -> None:
        self.inner.set_target(q_des)

    def track(self, t: float) -> None:
        self.inner.track(t)

    def reset(self) -> None:
        self.inner.reset()

    def follow_model(self) -> None:
        self.inner.follow_model()

    @property
    def qbar(self) -> FloatArray | None:
        return self.inner.qbar

    # ------------------------------------------------------------------ the sampled-data limit
    def sampled_data_number(self, period: float, q: ArrayLike) -> float:
        """T λ_max(M(q)⁻¹ D_L) at control period T [s] and pose q [rad]: the held damping is stable below
        :data:`SAMPLED_DATA_LIMIT` (= 2; module doc, "The sampled-data limit")."""
        r = self.robot
        m = pin.crba(r.model, self.data, r.configuration(r.vector(q, "q")))
        m = np.triu(m) + np.triu(m, 1).T
        from scipy.linalg import eigh  # on first use: scipy.linalg costs every start-up ~0.4 s

        return float(period * eigh(self.damping.matrix, m, eigvals_only=True)[-1])

    def check_control_period(self, period: float, q: ArrayLike) -> None:
        """Warn (:class:`~vsa_pin.SampledDataWarning`) where T λ_max(M⁻¹ D_L) ≥ 2 at the start pose q [rad], or at
        one of 32 poses sampled over the joint range, at control period T [s]."""
        start = self.sampled_data_number(period, q)
        poses = self.robot.sample_configurations(32, np.random.default_rng(0))
        worst = max([start, *(self.sampled_data_number(period, p) for p in poses)])
        if worst < SAMPLED_DATA_LIMIT:
            return
        where = "the start pose" if start >= SAMPLED_DATA_LIMIT else "poses of the joint range (not the start pose)"
        number = start if start >= SAMPLED_DATA_LIMIT else worst
        warnings.warn(
            f"LinkSideDamping: T λ_max(M⁻¹ D_L) = {number:.3g} at {where}, past the sampled-data limit 2 at the control "
            f"period T = {1e3 * period:.4g} ms (a scalar D_L must stay below 2 m / T, m the lightest link inertia): the "
            f"damping, read once a period and held, destabilises the links; lower D_L by a factor {number / 2:.3g} or "
            f"more, or raise the control rate above {number / (2 * period):.4g} Hz",
            SampledDataWarning, stacklevel=3,
        )

    # ------------------------------------------------------------------ the law
    def _inverse(self, bank: Any, target: FloatArray, start: FloatArray) -> FloatArray:
        """φ with ψ(φ) = target [N m], Newton from ``start`` (ψ is strictly increasing)."""
        phi = start.copy()
        for _ in range(30):
            f = bank.torque(phi) - target
            if np.max(np.abs(f)) <= 1e-12 * (1.0 + np.max(np.abs(target))):
                return phi
            phi = phi - f / bank.stiffness(phi)
        raise ConvergenceError("LinkSideDamping: the deflection of the virtual motor did not converge")

    def virtual_motor(self, state: Measurements) -> tuple[FloatArray, FloatArray]:
        """The virtual motor (η [rad], η̇ [rad/s]) the inner controller reads, from the measured q, q̇, θ, θ̇ (module doc,
        "The new motor coordinate"); keeps the link model's q̈, q⃛ and the springs' terms for :meth:`motor_torque`.

        Raises:
            ConvergenceError: The deflection η − q did not converge.
        """
        r = self.robot
        q, dq, th, dth = (np.asarray(x, dtype=float) for x in (state.q, state.dq, state.theta, state.dtheta))
        bank = r.spring_bank()
        d_l = self.damping.matrix
        d_q = np.asarray(r.link_damping)
        self._at = None
        phi = th - q
        tau, k, kk = bank.torque(phi), bank.stiffness(phi), bank.curvature(phi)
        # the link model: q̈ and its derivatives at this state (no external torque is known)
        pin.computeABADerivatives(r.model, self.data, r.configuration(q), dq, tau - d_q * dq)
        ddq = np.asarray(self.data.ddq).copy()
        minv = np.triu(self.data.Minv) + np.triu(self.data.Minv, 1).T
        phi_dot = dth - dq
        tau_dot = k * phi_dot
        dddq = self.data.ddq_dq @ dq + self.data.ddq_dv @ ddq + minv @ (tau_dot - d_q * ddq)
        # the virtual motor η: ψ(η − q) = ψ(θ − q) + D_L q̇, and its rate
        phi_e = self._inverse(bank, tau + d_l @ dq, phi)
        tau_e, k_e, kk_e = bank.torque(phi_e), bank.stiffness(phi_e), bank.curvature(phi_e)
        phi_e_dot = (tau_dot + d_l @ ddq) / k_e
        deta = dq + phi_e_dot
        self._at = _Operating(tau, k, kk, phi_dot, ddq, dddq, tau_e, k_e, kk_e, phi_e_dot, deta, dth)
        return q + phi_e, deta

    def motor_torque(self, u: ArrayLike) -> FloatArray:
        """τ_m [N m] for the inner controller's command u [N m] to the virtual motor, at the state of the last
        :meth:`virtual_motor` call (module doc, "The motor law"); 0 on joints without a motor."""
        if self._at is None:
            raise VsaPinError("LinkSideDamping.motor_torque needs a virtual_motor call first (the state it commands at)")
        r, s = self.robot, self._at
        d_l = self.damping.matrix
        d_th = np.asarray(r.motor_damping)
        b, inv_b = np.asarray(r.motor_inertia), r.inverse_motor_inertia
        eta_dd = self.inv_b_eta * (np.asarray(u, dtype=float) - s.tau_e - d_th * s.deta)  # the virtual motor's dynamics
        # θ = q + φ_d with ψ(φ_d) = ψ(η − q) − D_L q̇ = s: differentiate twice
        s_dd = s.kk_e * (s.phi_e_dot * s.phi_e_dot) + s.k_e * (eta_dd - s.ddq) - d_l @ s.dddq
        phi_dd = (s_dd - s.kk * (s.phi_dot * s.phi_dot)) / s.k
        theta_dd = s.ddq + phi_dd
        tau_m = b * theta_dd + s.tau + d_th * s.dth
        return np.asarray(np.where(inv_b > 0, tau_m, 0.0))

    def loop_law(self, times: FloatArray | None = None) -> LoopLaw | None:
        if not self._law_is(LinkSideDamping):
            return None
        inner = self.inner.loop_law(times)
        if inner is None:  # an inner law of the user's own: this one runs in Python
            return None
        setting = {"inner": inner, "damping": self.damping.matrix, "inv_b_eta": self.inv_b_eta}
        return LoopLaw("link_damping", setting, inner.q_des)

    def compute(self, state: Measurements) -> FloatArray:
        eta, deta = self.virtual_motor(state)
        u = self.inner.compute(_Virtual(getattr(state, "t", 0.0), np.asarray(state.q, dtype=float),
                                        np.asarray(state.dq, dtype=float), eta, deta))
        return self.motor_torque(u)

    def __repr__(self) -> str:
        return f"LinkSideDamping({self.inner!r}, D_L diag {np.round(np.diag(self.damping.matrix), 4).tolist()})"
