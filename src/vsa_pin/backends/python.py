"""The pure-Python backend: the readable reference of every hot loop, in NumPy and Pinocchio's bindings.

The compiled backend (:mod:`vsa_pin.backends.compiled`) repeats these algorithms operation
for operation; ``tests/test_native.py`` compares the two.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import VsaPinError
from .base import Backend, Integrator, QbarSolver

__all__ = ["MAX_STEP", "PythonBackend", "PythonIntegrator", "PythonQbarSolver"]

FloatArray = NDArray[np.float64]

MAX_STEP = 0.5  # [rad] largest Newton step on any joint (the kernel's MAX_STEP too)
FRICTION_VELOCITY = 0.01  # [rad/s] the smallest v of the motor's Coulomb friction f tanh(θ̇ / v) (the kernel's too)
FRICTION_TIME = 1e-3  # [s] τ: the motor friction's slope at rest, f / v, is at most B / τ (the kernel's too)


def friction_velocity(friction: Any, inv_b: Any) -> FloatArray:
    """v [rad/s] of the motor friction f tanh(θ̇ / v) per joint: √(v₀² + (f τ / B)²), so that f / (v B) ≤ 1/τ
    (:data:`FRICTION_VELOCITY` v₀, :data:`FRICTION_TIME` τ)."""
    return np.hypot(FRICTION_VELOCITY, np.asarray(friction, dtype=float) * FRICTION_TIME * np.asarray(inv_b, dtype=float))

_LAPACK: Any = None


def _lapack() -> Any:
    """scipy.linalg.lapack, imported on first use: scipy.linalg costs ~0.4 s of every start-up."""
    global _LAPACK
    if _LAPACK is None:
        from scipy.linalg import lapack

        _LAPACK = lapack
    return _LAPACK


def _lu_solve(J: FloatArray, b: FloatArray) -> FloatArray | None:
    """x with J x = b for a square J, by LU (the fallback where Cholesky fails)."""
    _, _, x, info = _lapack().dgesv(J, b)
    return x if info == 0 else None


def _scale(k: FloatArray, tau: FloatArray, abs_theta: FloatArray, q: FloatArray) -> float:
    """s = maxⱼ kⱼ(|θⱼ| + |qⱼ|) + |τⱼ| [N m]: the scale of the spring torques' round-off."""
    return float((k * (abs_theta + abs(q)) + abs(tau)).max())


class PythonQbarSolver(QbarSolver):
    """Newton on (61) in NumPy: ∂f_q/∂q = ∂g/∂q + K(θ − q) (62), globalised by a bounded step
    and backtracking on max|f_q|; g and ∂g/∂q from one Pinocchio call per iterate.

    ``bank`` gives the springs (default: the robot's, followed when σ changes).
    """

    def __init__(self, robot: Any, bank: Any = None) -> None:
        self.robot = robot
        self._fixed_bank = bank
        n = robot.nq
        self.q = np.zeros(n)
        self.theta = np.zeros(n)
        self.gravity = np.zeros(n)
        self.stiffness = np.zeros(n)
        self.factor: FloatArray | None = None
        self.iterations = 0
        self.residual = math.nan
        self._at: tuple[Any, ...] | None = None  # (K, τ, |θ|, q, tol, rtol) of the last solve
        self.converged = False
        self.solved = False

    @property
    def has_factor(self) -> bool:  # type: ignore[override]
        return self.factor is not None

    def results(self) -> tuple[Any, ...]:
        scale = self.scale  # once: it is only read for the result's record
        threshold = math.nan if self._at is None else self._at[4] + self._at[5] * scale
        return (
            self.q, self.iterations, self.residual, self.converged, self.theta, self.factor, self.stiffness,
            self.gravity, threshold, scale,
        )

    @property
    def scale(self) -> float:  # type: ignore[override]
        return 0.0 if self._at is None else _scale(*self._at[:4])

    @property
    def threshold(self) -> float:  # type: ignore[override]
        return math.nan if self._at is None else self._at[4] + self._at[5] * self.scale

    def forget(self) -> None:
        self.solved = False
        self.factor = None

    def solve(self, theta: FloatArray, q0: FloatArray, tol: float, rtol: float, max_iter: int) -> tuple[int, float]:
        self._newton(theta, np.array(q0, dtype=float), tol, rtol, max_iter)
        return self.iterations, self.residual

    coupling: FloatArray | None = None
    """∂²U/∂q∂θ (n × m) at the last converged solve of the general (61) (None after one with one motor per joint)."""

    def link_side(
        self, theta: FloatArray, dtheta: FloatArray, q_des: FloatArray, kp: Any, kd: Any, tol: float, rtol: float,
        max_iter: int, s_des: FloatArray | None = None, ks: FloatArray | None = None,
    ) -> tuple[FloatArray, int, float]:
        if getattr(self.robot, "has_stiffness_motors", False):
            if s_des is None or ks is None:
                raise VsaPinError("the generalised (66) on a robot with stiffness motors or motor pairs needs s_des and ks")
            return self.link_side_general(theta, dtheta, q_des, kp, kd, tol, rtol, max_iter, s_des, ks)
        if not self.solved:
            q = np.array(theta, dtype=float)
        elif self.factor is not None:  # first-order prediction q̄ + J_q̄ (θ − θ_prev)
            q = self.q + _lapack().dpotrs(self.factor, self.stiffness * (theta - self.theta))[0]
        else:
            q = self.q.copy()
        self._newton(theta, q, tol, rtol, max_iter)
        if not self.converged or self.factor is None:
            return np.full(self.robot.nq, np.nan), self.iterations, self.residual
        e = self.q - q_des
        u = self.gravity - self.stiffness * _lapack().dpotrs(self.factor, kp @ e)[0] - kd @ dtheta
        return u, self.iterations, self.residual

    def link_side_general(
        self, theta: FloatArray, dtheta: FloatArray, q_des: FloatArray, kp: Any, kd: Any, tol: float, rtol: float,
        max_iter: int, s_des: FloatArray, ks: FloatArray,
    ) -> tuple[FloatArray, int, float]:
        """The generalised (66) for any m (the kernel's ``link_side_many``): with H = ∂g/∂q + ∂²U/∂q² at q̄,
        u = ∂U/∂θ(θ, q̄) + (∂²U/∂q∂θ)ᵀ H⁻¹ K_P (q̄ − q_d) − K_D θ̇ − (∂s/∂θ)ᵀ K_S (s − s_d) [N m] (m),
        q̄ by :meth:`_newton` on the general (61) warm-started at the first-order prediction q̄ + J_q̄ (θ − θ_prev).
        Returns (u, iterations, residual); u is NaN where the solve did not converge."""
        robot = self.robot
        theta = np.asarray(theta, dtype=float)
        if not self.solved:
            q = np.array(robot.position_coordinates(theta), dtype=float)
        elif self.factor is not None and self.coupling is not None:  # J_q̄ Δθ = −H⁻¹ ∂²U/∂q∂θ Δθ
            q = self.q + _lapack().dpotrs(self.factor, -(self.coupling @ (theta - self.theta)))[0]
        else:
            q = self.q.copy()
        self._newton(theta, q, tol, rtol, max_iter, general=True)
        if not self.converged or self.factor is None or self.coupling is None:
            return np.full(len(theta), np.nan), self.iterations, self.residual
        bank = robot.spring_bank() if self._fixed_bank is None else self._fixed_bank
        pull = _lapack().dpotrs(self.factor, kp @ (self.q - q_des))[0]  # H⁻¹ K_P e
        u = robot._elastic.motor_torque(theta, self.q, bank) + self.coupling.T @ pull - kd @ dtheta
        if len(s_des):
            S = robot.stiffness_map
            u = u - S.T @ (np.asarray(ks, dtype=float) * (S @ theta - s_des))
        return np.asarray(u, dtype=float), self.iterations, self.residual

    def _newton(self, theta: FloatArray, q: FloatArray, tol: float, rtol: float, n_max: int, general: bool | None = None) -> None:
        """Globalised Newton from q: the hot path of (66), few NumPy calls per iteration.

        With m > n motors (or ``general``) it solves the general (61), g(q) + ∂U/∂q(θ, q) = 0, with the springs'
        −∂U/∂q and ∂²U/∂q² of :class:`~vsa_pin.model.actuators.ElasticModel` and |θ| of the round-off scale taken
        at the position coordinates, and keeps ∂²U/∂q∂θ at q̄ (:attr:`coupling`); with one motor per joint the
        springs are the bank's ψ(θ − q), ψ'(θ − q) (62), in one call. Same steps, same globalisation either way.

        Cholesky runs on the transposed (Fortran-ordered) view of the symmetric C-ordered
        matrix Pinocchio returns, so nothing is copied.
        """
        robot = self.robot
        bank = robot.spring_bank() if self._fixed_bank is None else self._fixed_bank
        model, data = robot.model, robot.data
        gder = pin.computeGeneralizedGravityDerivatives
        config = robot.configuration if robot.has_continuous_joints else None
        posv = _lapack().dposv
        n1 = robot.nq + 1
        if general is None:
            general = bool(getattr(robot, "has_stiffness_motors", False))
        if general:
            el = robot._elastic

            def springs(qq: FloatArray) -> tuple[FloatArray, FloatArray]:  # −∂U/∂q, ∂²U/∂q² (diagonal)
                return el.link_torque(theta, qq, bank), el.joint_stiffness(theta, qq, bank)

            abs_theta = np.abs(robot.position_coordinates(theta))
        else:
            evaluate = bank.evaluate if bank.single is None else bank.single.evaluate

            def springs(qq: FloatArray) -> tuple[FloatArray, FloatArray]:  # ψ(θ − q), ψ'(θ − q)
                return evaluate(theta - qq)

            abs_theta = np.abs(theta)
        G = gder(model, data, q if config is None else config(q))
        tau, k = springs(q)
        F = data.g - tau
        res = abs(F).max()
        it = 0
        # the relative criterion (the springs' round-off scale) is evaluated only where tol alone fails
        while res > tol and res > tol + rtol * _scale(k, tau, abs_theta, q) and it < n_max and res < math.inf:
            G.ravel()[::n1] += k  # ∂²U/∂q² = ∂g/∂q + K (62); ravel is a view of the C-ordered G
            _, dq, info = posv(G.T, F)
            if info:
                dq = _lu_solve(G, F)  # not positive definite here: (7) fails at q
                if dq is None:
                    break
            if res > 1.0:  # far from q̄: bound the step
                big = abs(dq).max()
                if big > MAX_STEP:
                    dq *= MAX_STEP / big
            t = 1.0
            while True:  # backtracking on max|f_q| (Armijo); the full step nearly always passes
                q_new = q - dq if t == 1.0 else q - t * dq
                G = gder(model, data, q_new if config is None else config(q_new))
                tau, k = springs(q_new)
                F = data.g - tau
                res_new = abs(F).max()
                if res_new <= (1.0 - 1e-4 * t) * res or t < 1e-6:
                    break
                t *= 0.5
            it += 1
            q, res = q_new, res_new
        self.q, self.theta, self.gravity, self.stiffness = q, np.array(theta, dtype=float), data.g.copy(), k
        self.iterations, self.residual, self.solved = it, float(res), True
        self._at = (k, tau, abs_theta, q, tol, rtol)
        self.converged = bool(res <= tol or res <= self.threshold)
        self.factor = None
        self.coupling = None
        if self.converged:  # Cholesky factor of ∂g/∂q + K for J_q̄ and the warm start (G is overwritten)
            G.ravel()[::n1] += k
            c, info = _lapack().dpotrf(G.T, overwrite_a=1, clean=0)
            self.factor = c if info == 0 else None
            if general:
                self.coupling = robot._elastic.coupling(np.asarray(theta, dtype=float), q, bank)


class PythonIntegrator(Integrator):
    """RK4 of the plant in NumPy, ẋ from Pinocchio's ABA; follows the robot's springs."""

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self._bank = None
        self._contact: Any = None
        self._f: Any = None
        self._k1: tuple[FloatArray, FloatArray, FloatArray | None] | None = None
        self.held: NDArray[np.bool_] | None = None  # motors the stick–slip friction holds over the step (θ̈ = 0)

    def hold(self, held: Any) -> None:
        held = np.asarray(held, dtype=bool)
        now = self.held
        if not held.any():
            changed, new = now is not None, None
        else:
            changed, new = now is None or not np.array_equal(held, now), held.copy()
        if changed:
            self.held = new
            self._k1 = None  # the last stage was computed with the other mask

    def _rhs(self) -> Any:
        bank, contact = self.robot.spring_bank(), self.robot.contact_model()
        if bank is not self._bank or contact is not self._contact or self._f is None:  # σ or the world changed
            self._bank, self._contact = bank, contact
            self._f = self._make_rhs(bank, contact)
            self._k1 = None
        return self._f

    def _make_rhs(self, bank: Any, contact: Any) -> Any:
        """ẋ(x, τ_m B⁻¹, τ_ext) as a closure over locals: the hot loop of the simulator, x = (q, q̇, θ, θ̇) of 2n + 2m:

            M q̈ + C q̇ + g = τ_s + τ_ext − D_q q̇ (+ end stops, contact)
            B θ̈ = τ_m − ∂U/∂θ − D_θ θ̇ − friction(θ̇) (+ range stops)

        τ_s = ψ(θ − q) = ∂U/∂θ with one motor per joint; −∂U/∂q and ∂U/∂θ of the elastic model with m > n motors
        (stiffness motors, pairs), which also have range stops. ``contact`` (a
        :class:`~vsa_pin.contact.ContactModel`, or None) adds the environment's forces on the links as external
        forces in ABA. Motors the stick–slip friction holds (:meth:`hold`) get θ̈ = 0.
        """
        r = self.robot
        n, m = r.nq, r.nm
        model, data, aba, cat = r.model, r.data, pin.aba, np.concatenate
        config = r.configuration if r.has_continuous_joints else None
        if getattr(r, "has_stiffness_motors", False):
            elastic = r._elastic.evaluate

            def springs(th: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
                return elastic(th, q, bank)

            layout = r._layout
            ranges = bool(np.any(layout.motor_stop_stiffness))
            range_stop = layout.stop_torque
        else:
            torque = bank.torque

            def springs(th: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
                tau = torque(th - q)
                return tau, tau

            ranges, range_stop = False, None
        d_q, d_th, inv_b = np.asarray(r.link_damping), np.asarray(r.motor_damping), r.inverse_motor_inertia
        friction = np.asarray(r.motor_friction)
        rubs = bool(np.any(friction))
        slip = friction_velocity(friction, inv_b)
        stops = bool(np.any(np.asarray(r.end_stop_stiffness)))
        stop = r.end_stop_torque
        n2, n3 = 2 * n, 2 * n + m
        touches = contact.joint_forces if contact is not None and not contact.empty else None
        integrator = self

        def rhs(x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None) -> FloatArray:
            q, dq, th, dth = x[:n], x[n:n2], x[n2:n3], x[n3:]
            tau, demand = springs(th, q)
            link = tau - d_q * dq if tau_ext is None else tau + tau_ext - d_q * dq
            if stops:  # compliant end stops at the position limits
                link = link + stop(q, dq)
            qc = q if config is None else config(q)
            fext = None if touches is None else touches(qc, dq)
            ddq = aba(model, data, qc, dq, link) if fext is None else aba(model, data, qc, dq, link, fext)
            motor = demand + d_th * dth
            if rubs:  # Coulomb friction on the motor, regularised
                motor = motor + friction * np.tanh(dth / slip)
            if ranges:  # compliant stops at the motors' ranges
                motor = motor - range_stop(th, dth)
            out = cat((dq, ddq, dth, tm_b - motor * inv_b))
            held = integrator.held
            if held is not None:  # stuck: the static friction balances the rest
                out[n3:][held] = 0.0
            return out

        return rhs

    def rhs(self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None) -> FloatArray:
        return self._rhs()(x, tm_b, tau_ext)

    def forget(self) -> None:
        self._k1 = None

    def fixed(self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None, h: float, substeps: int) -> FloatArray:
        f = self._rhs()
        h2, h6 = 0.5 * h, h / 6.0
        for _ in range(substeps):
            k1 = f(x, tm_b, tau_ext)
            k2 = f(x + h2 * k1, tm_b, tau_ext)
            k3 = f(x + h2 * k2, tm_b, tau_ext)
            k4 = f(x + h * k3, tm_b, tau_ext)
            x = x + h6 * (k1 + 2.0 * (k2 + k3) + k4)
        self._k1 = None
        return x

    def adaptive(
        self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None, dt: float, h_ctl: float, atol: float, rtol: float,
        budget: int,
    ) -> tuple[FloatArray, float, int, int, float]:
        f = self._rhs()
        cached = self._k1
        if cached is not None and (
            cached[2] is tau_ext or (tau_ext is not None and cached[2] is not None and np.array_equal(cached[2], tau_ext))
        ):  # the last stage at this x: τ_m/B enters the motor rows alone, and linearly
            k1 = cached[0]
            if not np.array_equal(cached[1], tm_b):
                k1 = k1.copy()
                k1[2 * self.robot.nq + self.robot.nm :] += tm_b - cached[1]
        else:
            k1 = f(x, tm_b, tau_ext)
        accepted = rejected = 0
        left = dt
        while left > 0.0:
            if accepted + rejected >= budget > 0:  # the sub-step collapsed: stop where it got to, the caller reports
                self._k1 = None
                return x, h_ctl, accepted, rejected, left
            m = math.ceil(left / h_ctl - 1e-9)
            h = left / m  # equal sub-steps over what is left of the step
            k2 = f(x + (0.5 * h) * k1, tm_b, tau_ext)
            k3 = f(x + (0.5 * h) * k2, tm_b, tau_ext)
            k4 = f(x + h * k3, tm_b, tau_ext)
            x_new = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
            k5 = f(x_new, tm_b, tau_ext)
            err = float(np.max(np.abs(k4 - k5) / (atol + rtol * np.abs(x_new)))) * (h / 6.0)
            if not math.isfinite(err):
                self._k1 = None
                return x_new, h_ctl, accepted, rejected, 0.0  # the caller reports the non-finite state
            # 3rd-order estimate: error ∝ h⁴; aim at half the tolerance, change h by ≤ ×5
            h_ctl = h * min(5.0, max(0.2, 0.9 * (0.5 / max(err, 1e-12)) ** 0.25))
            if err <= 1.0:
                x, k1 = x_new, k5
                left -= h
                accepted += 1
                if m == 1:
                    break
            else:
                rejected += 1
        self._k1 = (k1, tm_b, tau_ext)
        return x, h_ctl, accepted, rejected, 0.0


class PythonBackend(Backend):
    """The reference backend: every algorithm in NumPy over Pinocchio's Python bindings."""

    name = "python"

    def __init__(self, robot: Any) -> None:
        self.robot = robot

    def springs_changed(self, bank: Any) -> None:
        """Nothing to reload: the solvers and integrators read ``robot.spring_bank()``."""

    def contacts_changed(self, model: Any) -> None:
        """Nothing to reload: the integrators read ``robot.contact_model()``."""

    def contact_rows(self, model: Any, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        r = self.robot
        n, m, k = r.nq, len(x), len(model.objects)
        force, point, depth, energy = np.zeros((m, k, 3)), np.full((m, k, 3), np.nan), np.zeros((m, k)), np.zeros(m)
        for i, row in enumerate(x):
            force[i], point[i], depth[i], energy[i] = model.per_object(r.configuration(row[:n]), row[n : 2 * n])
        return force, point, depth, energy

    def qbar_solver(self, bank: Any = None) -> PythonQbarSolver:
        return PythonQbarSolver(self.robot, bank)

    def integrator(self) -> PythonIntegrator:
        return PythonIntegrator(self.robot)

    def link_energies(self, q: FloatArray, dq: FloatArray | None) -> tuple[FloatArray | None, FloatArray]:
        r = self.robot
        model, data, config = r.model, r.data, r.configuration
        v_g = np.array([pin.computePotentialEnergy(model, data, config(qi)) for qi in q])
        if dq is None:
            return None, v_g
        kin = np.array([pin.computeKineticEnergy(model, data, config(qi), vi) for qi, vi in zip(q, dq)])
        return kin, v_g
