"""The paper's energy functions, for monitoring stability.

* :func:`plant_energy` — H = T + U (39), the plant's total energy, (58) + (59); with m motors (stiffness
  motors, pairs) T has every motor's ½ B θ̇² and U is U(θ, q) + V_g(q), a stiffness motor's preload included.
* :func:`link_side_energy` — V = T + U(θ, q) + V_C(θ, q̄) (28) with
  V_C = −U(θ, q̄) + ½ eᵀ K_P e, e = q̄ − q_d (29): the Lyapunov function of (66)/(27),
  V̇ = −ẋᵀ D ẋ − θ̇ᵀ K_D θ̇ ≤ 0 (41).
* :func:`motor_pd_energy` — V₁ = T + U(x) + V_C1(x) (11) with
  V_C1 = −U(x_d) − ∂U/∂x(x_d)ᵀ (x − x_d) + ½ θ̃ᵀ K_P θ̃ (12), θ̃ = θ − θ_d: the Lyapunov
  function of (65)/(10) when K_P is above its bound, V̇₁ = −ẋᵀ D ẋ − θ̇ᵀ K_D θ̇ (19).
  At x_d, ∂U/∂θ = ψ(θ_d − q_d) = g(q_d) and ∂U/∂q = 0 (61).

Each takes one state or a time series: arrays with one row per sample (``q``, ``dq``,
``theta``, ``dtheta``, ``qbar``, ``q_des`` of shape (samples, n), gains (samples, n, n)),
and returns a float or one value per sample. With the torque loop (56) the motor kinetic
energy is ½ θ̇ᵀ B_θ θ̇ (57): pass ``motor_inertia=B_θ``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .robot import VSARobot

__all__ = [
    "kinetic_energy",
    "link_side_energy",
    "link_side_shaping",
    "motor_pd_energy",
    "motor_pd_shaping",
    "motor_pd_shaping_many",
    "plant_energy",
    "potential_energy",
    "unique_rows",
]

FloatArray = NDArray[np.float64]


def _rows(x: ArrayLike) -> FloatArray:
    return np.atleast_2d(np.asarray(x, dtype=float))


def _out(values: FloatArray, single: bool) -> float | FloatArray:
    return float(values[0]) if single else values


def _quadratic(gain: ArrayLike, e: FloatArray) -> FloatArray:
    """½ eᵀ K e per row, K a scalar, a per-joint vector, a matrix or one matrix per row."""
    g = np.asarray(getattr(gain, "matrix", gain), dtype=float)
    if g.ndim == 0:
        return 0.5 * float(g) * np.einsum("ij,ij->i", e, e)
    if g.ndim == 1:
        return 0.5 * np.einsum("ij,j,ij->i", e, g, e)
    if g.ndim == 2:
        return 0.5 * np.einsum("ij,jk,ik->i", e, g, e)
    return 0.5 * np.einsum("ij,ijk,ik->i", e, g, e)


def _link_energies(robot: VSARobot, q: FloatArray, dq: FloatArray | None) -> tuple[FloatArray | None, FloatArray]:
    """Per row: link kinetic energy ½ q̇ᵀ M(q) q̇ (None without q̇) and gravity potential V_g(q) [J]."""
    return robot.engine.link_energies(np.asarray(q, dtype=float), None if dq is None else np.asarray(dq, dtype=float))


def _spring_potential(robot: VSARobot, q: FloatArray, theta: FloatArray) -> FloatArray:
    """Σ_i V_ψ(θ_i − q_i, σ_i) [J] per row, σ = ``robot.sigma``; U(θ, q) with stiffness motors or pairs."""
    if robot.has_stiffness_motors:
        return np.atleast_1d(np.asarray(robot.elastic_potential(theta, q), dtype=float))
    return robot.spring_bank().potential(theta - q).sum(axis=1)


def _motor_kinetic(robot: VSARobot, dth: FloatArray, motor_inertia: ArrayLike | None) -> FloatArray:
    b = np.asarray(robot.motor_inertia if motor_inertia is None else motor_inertia, dtype=float)
    return 0.5 * np.einsum("ij,j,ij->i", dth, b * np.ones(robot.nm), dth)


def kinetic_energy(robot: VSARobot, q: ArrayLike, dq: ArrayLike, dtheta: ArrayLike, motor_inertia: ArrayLike | None = None) -> Any:
    """T = ½ q̇ᵀ M(q) q̇ + ½ θ̇ᵀ B θ̇ [J] (58); ``motor_inertia`` replaces B (e.g. B_θ of (57))."""
    single = np.ndim(q) == 1
    link, _ = _link_energies(robot, _rows(q), _rows(dq))
    return _out(link + _motor_kinetic(robot, _rows(dtheta), motor_inertia), single)  # type: ignore[operator]


def potential_energy(robot: VSARobot, q: ArrayLike, theta: ArrayLike) -> Any:
    """U(θ, q) = V_ψ(θ − q, σ) + V_g(q) [J] (59), σ = ``robot.sigma``."""
    single = np.ndim(q) == 1
    q, th = _rows(q), _rows(theta)
    _, v_g = _link_energies(robot, q, None)
    return _out(v_g + _spring_potential(robot, q, th), single)


def plant_energy(robot: VSARobot, state: Any, motor_inertia: ArrayLike | None = None) -> Any:
    """H = T + U(θ, q) [J] (39) of a state (or states) with ``q, dq, theta, dtheta`` (with stiffness motors or pairs
    also the motors' range stops' springs)."""
    single = np.ndim(state.q) == 1
    q, th = _rows(state.q), _rows(state.theta)
    link, v_g = _link_energies(robot, q, _rows(state.dq))  # one pass for T and V_g
    kinetic = link + _motor_kinetic(robot, _rows(state.dtheta), motor_inertia)  # type: ignore[operator]
    h = kinetic + v_g + _spring_potential(robot, q, th)
    if robot.has_stiffness_motors:  # the springs of the motors' range stops store energy too
        h = h + np.atleast_1d(robot.motor_stop_potential(th))
    return _out(h, single)


def link_side_shaping(robot: VSARobot, theta: ArrayLike, qbar: ArrayLike, kp: ArrayLike, q_des: ArrayLike) -> FloatArray:
    """V_C = −U(θ, q̄) + ½ eᵀ K_P e [J] of (29), e = q̄ − q_d, one value per row: V = H + V_C (28)."""
    qbar, theta = _rows(qbar), _rows(theta)
    return -np.atleast_1d(potential_energy(robot, qbar, theta)) + _quadratic(kp, qbar - _rows(q_des))


def motor_pd_shaping(robot: VSARobot, theta: ArrayLike, kp: ArrayLike, q_des: ArrayLike, theta_des: ArrayLike | None = None) -> FloatArray:
    """V_C1 = −U(x_d) − ∂U/∂x(x_d)ᵀ (x − x_d) + ½ θ̃ᵀ K_P θ̃ [J] of (12), per row: V₁ = H + V_C1 (11)."""
    theta = _rows(theta)
    q_des = np.broadcast_to(_rows(q_des), theta.shape)
    targets, which = unique_rows(q_des)  # targets change only at events
    g_des = np.array([robot.gravity(qd) for qd in targets])
    if theta_des is None:
        th_targets = robot.motor_position_for(targets)  # all targets at once
        u_des = np.atleast_1d(potential_energy(robot, targets, th_targets))[which]
        th_des = th_targets[which]
    else:
        th_des = np.broadcast_to(_rows(theta_des), theta.shape)
        u_des = np.atleast_1d(potential_energy(robot, q_des, th_des))
    d_theta = theta - th_des
    return -u_des - np.einsum("ij,ij->i", g_des[which], d_theta) + _quadratic(kp, d_theta)


def motor_pd_shaping_many(
    robot: VSARobot, theta: ArrayLike, kp: ArrayLike, q_des: ArrayLike, s_des: ArrayLike, ks: ArrayLike
) -> FloatArray:
    """V_C1 [J] of the generalised motor PD (65) with m motors, per row: V₁ = H + V_C1 (11)–(12),

        V_C1 = −U(x_d) − ∂U/∂θ(x_d)ᵀ θ̃ + ½ θ̃ᵀ (Pᵀ K_P P + Sᵀ K_S S) θ̃,  θ̃ = θ − θ_d,  θ_d = motors_for(q_d, s_d),

    U the potential of H (gravity, springs, range stops), P and S the position and stiffness coordinates' maps. Its
    Hessian at x_d is the one :meth:`~vsa_pin.controllers.MotorPDController.minimum_gain` bounds. Rows: θ (m), K_P
    (n × n), q_d (n), s_d and K_S (m − n, K_S diagonal).
    """
    theta = _rows(theta)
    q_des, s_des = np.broadcast_to(_rows(q_des), (len(theta), robot.nq)), _rows(s_des)
    targets, which = unique_rows(np.hstack([q_des, np.broadcast_to(s_des, (len(theta), s_des.shape[1]))]))
    n, m = robot.nq, robot.nm
    u_des, g_des, th_des = np.empty(len(targets)), np.empty((len(targets), m)), np.empty((len(targets), m))
    for k, row in enumerate(targets):
        qd, sd = row[:n], row[n:]
        th_des[k] = robot.motors_for(qd, sd)
        u_des[k] = (robot.gravity_potential(qd) + float(robot.elastic_potential(th_des[k], qd))
                    + float(np.sum(robot.motor_stop_potential(th_des[k]))))
        g_des[k] = robot.elastic_motor_torque(th_des[k], qd)  # ∂U/∂θ at x_d; ∂U/∂q is 0 there (rest)
    d = theta - th_des[which]
    P = np.column_stack([np.asarray(robot.position_coordinates(e), dtype=float) for e in np.eye(m)])
    p, sc = d @ P.T, d @ np.asarray(robot.stiffness_map, dtype=float).T
    quad = _quadratic(kp, p) + 0.5 * np.einsum("ij,ij,ij->i", sc, np.broadcast_to(_rows(ks), sc.shape), sc)
    return np.asarray(-u_des[which] - np.einsum("ij,ij->i", g_des[which], d) + quad)


def link_side_energy(robot: VSARobot, state: Any, qbar: ArrayLike, kp: ArrayLike, q_des: ArrayLike, motor_inertia: ArrayLike | None = None) -> Any:
    """V of (28)–(29) [J]: a state, its q̄(θ) [rad], the gain K_P [N m/rad] and target q_d [rad]."""
    single = np.ndim(state.q) == 1
    v_c = link_side_shaping(robot, state.theta, qbar, kp, q_des)
    return _out(np.atleast_1d(plant_energy(robot, state, motor_inertia)) + v_c, single)


def motor_pd_energy(
    robot: VSARobot, state: Any, kp: ArrayLike, q_des: ArrayLike, motor_inertia: ArrayLike | None = None, theta_des: ArrayLike | None = None
) -> Any:
    """V₁ of (11)–(12) [J] for the motor PD (65) at gain K_P [N m/rad] and target q_d [rad]."""
    single = np.ndim(state.q) == 1
    v_c1 = motor_pd_shaping(robot, state.theta, kp, q_des, theta_des)
    return _out(np.atleast_1d(plant_energy(robot, state, motor_inertia)) + v_c1, single)


def unique_rows(rows: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The distinct rows of a (samples, n) array that changes in runs, and each row's index among them.

    Linear in the samples (``np.unique(axis=0)`` sorts): what a log of settings that change
    only at events needs.
    """
    rows = np.asarray(rows)
    starts = np.concatenate([[0], np.flatnonzero(np.any(rows[1:] != rows[:-1], axis=1)) + 1])
    index: dict[bytes, int] = {}
    run_ids = [index.setdefault(rows[s].tobytes(), len(index)) for s in starts]
    which = np.repeat(run_ids, np.diff(np.append(starts, len(rows))))
    first = {v: s for s, v in zip(starts.tolist(), run_ids)}
    return rows[[first[v] for v in range(len(index))]], which
