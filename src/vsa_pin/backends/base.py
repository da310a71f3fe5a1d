"""The backend protocol: what every backend provides (see :mod:`vsa_pin.backends`)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Backend", "Integrator", "LAW_KINDS", "LoopLaw", "LoopStatus", "QbarSolver"]

FloatArray = NDArray[np.float64]


class LoopStatus(IntEnum):
    """Why a stretch of closed-loop cycles run in one call stopped; the compiled kernel uses the same names and values."""

    DONE = 0
    """Every cycle asked for ran."""
    NON_FINITE = 1
    """The last cycle's step would leave a non-finite state (logged, not stepped)."""
    DEFLECTION_LIMIT = 2
    """The last cycle's step would change which springs are past ``max_deflection`` (logged, not stepped)."""
    LAW_FAILED = 3
    """The controller's command at the next cycle could not be computed (a q̄ solve did not converge, or its own
    ``compute`` raised): its state is logged, nothing else."""
    STEP_BUDGET = 4
    """The last cycle's adaptive step ran out of its sub-step budget (logged, not stepped)."""


LAW_KINDS = ("cartesian", "link_damping", "link_pd", "link_side", "motor_pd", "python")
"""The controller laws a backend's closed loop knows (:class:`LoopLaw`)."""


@dataclass(frozen=True)
class LoopLaw:
    """What a controller's law needs from a backend that runs stretches of control cycles in one call.

    A controller states it (:meth:`~vsa_pin.controllers.Controller.loop_law`); the loop never asks which
    controller it runs. ``kind`` is one of :data:`LAW_KINDS`:

    * ``"link_side"`` (66): ``solver`` (the controller's :class:`QbarSolver`), ``q_des``, ``kp``, ``kd``
      (n × n), ``tol``, ``rtol``, ``max_iter`` of the q̄ solve; on a robot with m > n motors the generalised (66),
      ``kd`` m × m, with ``s_des`` s_d [rad] (m − n values, or one row per cycle) and ``ks`` K_S (m − n values);
    * ``"motor_pd"`` (65): ``g_des`` g(q_d) [N m], ``theta_des`` θ_d [rad], ``kp``, ``kd``; with m > n motors
      ``g_des`` ∂U/∂θ(θ_d, q_d) and ``theta_des`` θ_d (m), ``kp`` the motor-space stiffness Pᵀ K_P P + Sᵀ K_S S and
      ``kd`` (m × m);
    * ``"link_pd"`` (67): ``q_des``, ``kp``, ``kd`` (g(q) on the controller's model);
    * ``"cartesian"`` (the Cartesian impedance): ``solver``, ``task`` (its
      :meth:`~vsa_pin.controllers.CartesianImpedanceController.task_setting`), ``kd``, ``tol``, ``rtol``,
      ``max_iter``;
    * ``"python"``: ``command(cycle, t, q, dq, theta, dtheta) -> u`` [N m] (m values), or None where it raised (a
      controller's own ``compute``, called back from the loop);
    * ``"link_damping"``: ``inner`` (the inner controller's :class:`LoopLaw`), ``damping`` D_L (n × n),
      ``inv_b_eta`` 1/B_η.

    A setting given per cycle (a reference q_d(t)) has one row per cycle of the stretch. ``q_des`` [rad] is the
    target the log shows: one row per cycle, or one for all; ``stiffness`` (s_d rows or row, K_S) the stiffness
    target and gain the log shows on a robot with stiffness motors or motor pairs (None elsewhere).
    """

    kind: str
    setting: dict[str, Any] = field(default_factory=dict)
    q_des: FloatArray | None = None
    stiffness: tuple[FloatArray, FloatArray] | None = None


class QbarSolver(ABC):
    """Globalised Newton on f_q(q) = g(q) − ψ(θ − q, σ) (61), keeping its last solution.

    With m > n motors it solves the general (61), g(q) + ∂U/∂q(θ, q) = 0, θ of m values (|θⱼ| below then
    stands for the joint's position coordinate).

    A solve stops when max|f_q| ≤ ``tol`` + ``rtol`` · s [N m], s = maxⱼ kⱼ(|θⱼ| + |qⱼ|) + |τⱼ|
    the scale of the spring torques' round-off (stiff springs cannot do better than about
    k |θ| ε).

    After a solve: ``q`` q̄ [rad], ``theta`` θ [rad], ``gravity`` g(q̄) [N m], ``stiffness``
    K [N m/rad], ``factor`` the upper Cholesky factor of ∂g/∂q + K (62) (column-major, None
    if the solve did not converge), ``iterations``, ``residual`` [N m], ``threshold`` the
    tol + rtol · s it was held to [N m], ``scale`` s [N m], ``converged``; ``solved`` and ``has_factor`` say
    whether they are set.
    """

    q: FloatArray
    theta: FloatArray
    gravity: FloatArray
    stiffness: FloatArray
    factor: FloatArray | None
    iterations: int
    residual: float
    threshold: float
    scale: float
    converged: bool
    solved: bool
    has_factor: bool

    @abstractmethod
    def solve(self, theta: FloatArray, q0: FloatArray, tol: float, rtol: float, max_iter: int) -> tuple[int, float]:
        """Newton from q0 [rad] at θ [rad] to max|f_q| ≤ tol + rtol · s [N m]; returns (iterations, residual)."""

    @abstractmethod
    def link_side(
        self, theta: FloatArray, dtheta: FloatArray, q_des: FloatArray, kp: Any, kd: Any, tol: float, rtol: float,
        max_iter: int, s_des: FloatArray | None = None, ks: FloatArray | None = None,
    ) -> tuple[FloatArray, int, float]:
        """(66): u = g(q̄) − J_q̄ᵀ K_P (q̄ − q_d) − K_D θ̇ [N m], q̄ warm-started from the kept solution.

        On a robot with stiffness motors or motor pairs (m > n) the generalised (66),
        u = ∂U/∂θ(θ, q̄) − J_q̄ᵀ K_P (q̄ − q_d) − (∂s/∂θ)ᵀ K_S (s − s_d) − K_D θ̇ (m values), with ``s_des``
        s_d [rad] and ``ks`` K_S [N m/rad] (m − n values each, diagonal K_S) required, J_q̄ = −H⁻¹ ∂²U/∂q∂θ;
        the solve then also keeps ``coupling`` ∂²U/∂q∂θ (n × m) at q̄.

        ``kp``, ``kd`` are :class:`~vsa_pin.controllers.Gain` s. Returns (u, iterations,
        residual); u is NaN where the solve did not converge.
        """

    @abstractmethod
    def forget(self) -> None:
        """The next solve starts cold (σ changed, or a new run)."""

    def results(self) -> tuple[Any, ...]:
        """(q, iterations, residual, converged, theta, factor, stiffness, gravity, threshold, scale) of the last solve."""
        return (
            self.q, self.iterations, self.residual, self.converged, self.theta, self.factor, self.stiffness,
            self.gravity, self.threshold, self.scale,
        )


class Integrator(ABC):
    """RK4 sub-steps of x = (q, q̇, θ, θ̇) under τ_m B⁻¹ and τ_ext [N m] held (plant (53)–(55))."""

    @abstractmethod
    def rhs(self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None) -> FloatArray:
        """ẋ at x for τ_m B⁻¹ [1/s²] and τ_ext [N m]."""

    @abstractmethod
    def fixed(self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None, h: float, substeps: int) -> FloatArray:
        """``substeps`` equal RK4 sub-steps of h [s]; the new state."""

    @abstractmethod
    def adaptive(
        self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None, dt: float, h: float, atol: float, rtol: float,
        budget: int,
    ) -> tuple[FloatArray, float, int, int, float]:
        """Error-controlled RK4 over dt [s] from sub-step size h [s]; (x, next h, accepted, rejected, left).

        The embedded 3rd-order estimate through the first-same-as-last stage, k₁ of the
        next call reused when its inputs are the same. After ``budget`` sub-steps (accepted
        and rejected; 0: no budget) it stops short: x is where it got to and ``left`` [s]
        the part of dt not integrated (0 when the step is complete, or ended non-finite).
        """

    @abstractmethod
    def forget(self) -> None:
        """The next step computes a fresh k₁ (σ changed, or the state stopped being finite)."""

    @abstractmethod
    def hold(self, held: Any) -> None:
        """From now on, the motors marked in ``held`` (m booleans) stay at rest: their θ̈ is 0 (they stick, the static
        friction balancing the torque on them; :meth:`~vsa_pin.Plant.stuck_motors`); the next step computes a fresh k₁."""


class Backend(ABC):
    """One robot's implementation of the hot loops.

    Attributes:
        name: ``"python"`` or ``"native"`` (the registry's key).
        fuses_loop: Whether :meth:`run_loop` runs stretches of closed-loop cycles in one call.
    """

    name: str = ""
    fuses_loop: bool = False

    @abstractmethod
    def springs_changed(self, bank: Any) -> None:
        """The robot's springs are now ``bank`` (σ was set)."""

    @abstractmethod
    def contacts_changed(self, model: Any) -> None:
        """The robot's contact model is now ``model`` (a :class:`~vsa_pin.contact.ContactModel`, or None: nothing to touch)."""

    @abstractmethod
    def contact_rows(self, model: Any, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Per row of states x = (q, q̇, θ, θ̇) and per object of ``model``, in the world frame: the total force on the
        arm [N] (rows, objects, 3), the force-weighted contact point [m] (NaN where none), the deepest
        penetration [m] (rows, objects); and the contact energy Σ ½ k d̂² [J] over the touching pairs (rows,)."""

    @abstractmethod
    def qbar_solver(self, bank: Any = None) -> QbarSolver:
        """A new solver of (61) at the robot's springs, or at those of ``bank`` (another σ)."""

    @abstractmethod
    def integrator(self) -> Integrator:
        """A new integrator of the plant."""

    @abstractmethod
    def link_energies(self, q: FloatArray, dq: FloatArray | None) -> tuple[FloatArray | None, FloatArray]:
        """Per row of q, q̇: link kinetic energy ½ q̇ᵀ M q̇ (None without q̇) and gravity potential V_g(q) [J]."""

    def make_law(self, law: LoopLaw) -> Any:
        """This backend's runnable form of a controller's law, on this robot (the controller's model);
        only where :attr:`fuses_loop`."""
        raise NotImplementedError(f"the {self.name} backend runs the closed loop cycle by cycle")

    def run_loop(
        self, plant: Any, law: Any, cycles: int, t0: float, tau_ext: FloatArray | None, ratio: FloatArray | None,
        logs: tuple[FloatArray, ...], row: int, sensors: Any = None, contact: Any = None,
    ) -> tuple[int, LoopStatus]:
        """Run up to ``cycles`` control periods of ``plant.dt`` of a controller's law on ``plant`` in one call
        (only where :attr:`fuses_loop`), the first at time t0 [s].

        ``contact`` (or None) is (the plant's :class:`~vsa_pin.contact.ContactModel`, the recorder's
        (force, point, depth, energy, filled) rows): the loop writes each stepped cycle's
        :meth:`contact_rows` at its start x there, from the plant's own evaluation, and marks it filled.

        ``law`` is :meth:`make_law`'s (on the controller's model), ``ratio`` B B_θ⁻¹ of a torque
        loop (56) around it (or None), ``logs`` the (x, u, τ_m, q̄) arrays written from ``row`` on
        (q̄ only for a law that computes it); τ_ext [N m] is held over the whole stretch. With
        ``sensors`` (a :class:`~vsa_pin.sensors.SensorModel`) the controller reads them, not the
        plant. A cycle whose step would change which springs are past ``max_deflection``, end
        non-finite or run out of the plant's sub-step budget (:attr:`~vsa_pin.Plant.step_budget`) is
        logged but not stepped, and one whose law fails (:attr:`LoopStatus.LAW_FAILED`) is not logged
        past x: the caller redoes or reports it. The plant takes the state reached
        (:meth:`~vsa_pin.Plant.take_state`).

        Returns:
            (cycles logged, :class:`LoopStatus`).
        """
        raise NotImplementedError(f"the {self.name} backend runs the closed loop cycle by cycle")
