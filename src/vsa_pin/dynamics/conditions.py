"""Conditions (7), (8) of the paper for a VSA robot, and the gain bound of footnote 6.

For the model (53)–(55) the potential is U(θ, q) = V_ψ(θ − q, σ) + V_g(q) (59), so

* ∂²U/∂q² = K(φ) + ∂g/∂q (62), with K = diag(∂ψ/∂φ): condition (7) asks
  α₂ > λ(K + ∂g/∂q) > α₁ > 0 everywhere — the springs must hold the arm in gravity;
* ∂²U/∂q∂θ = −K (63): condition (8) asks α₃ > ‖K‖ and K nonsingular (smallest
  stiffness α₄ > 0), which bounded, strictly increasing springs give.

Because K is diagonal and λ_min(K + G) grows with every entry of K, the extreme values
over the admissible deflections |φ| ≤ max_deflection are reached with each spring at its
own minimum (for α₁) or maximum (for α₂) stiffness. The configuration dependence is
estimated by sampling the joint range (seeded) and refining the worst samples locally, so
α₁ and α₂ are estimates, accurate for the sampled range.

Footnote 6: controller (10)/(65) is stable for gains with ‖K_p + ∂²U/∂θ²‖ > α₃²/α₁; with
∂²U/∂θ² = K ⪰ α₄ I this holds for a scalar gain k_p > α₃²/α₁ − α₄ [N m/rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import VsaPinError

if TYPE_CHECKING:
    from .robot import VSARobot

__all__ = [
    "ConditionReport",
    "JointCondition",
    "MIN_SAMPLES",
    "SIGMA_SAMPLES",
    "check_conditions",
    "check_samples",
    "diffeomorphism_margin",
]

SIGMA_SAMPLES = 41
"""Points of σ's range (and of the deflection range) where a pair's or stiffness motor's joint is evaluated."""

UNBOUNDED_SPAN = 1.0
"""[rad] How far past the initial σ an unbounded stiffness range is sampled."""

FloatArray = NDArray[np.float64]


def _unit(kind: str) -> str:
    return "N/m" if kind == "prismatic" else "N m/rad"


@dataclass(frozen=True)
class JointCondition:
    """One joint's part of condition (7).

    Attributes:
        name: Joint name.
        stiffness_min: Smallest spring stiffness over |φ| ≤ max_deflection [N m/rad].
        stiffness_max: Largest spring stiffness over that range [N m/rad].
        gravity_stiffness: Largest destabilising gravity stiffness −(∂g/∂q)_ii over the
            joint range [N m/rad] (0 if gravity never destabilises the joint).
        unit: ``"N m/rad"`` (``"N/m"`` for a prismatic joint).
    """

    name: str
    stiffness_min: float
    stiffness_max: float
    gravity_stiffness: float
    unit: str = "N m/rad"

    @property
    def ok(self) -> bool:
        """Whether the spring alone can hold this joint against gravity."""
        return self.stiffness_min > self.gravity_stiffness

    def message(self) -> str:
        """One line about this joint."""
        u = self.unit
        if self.ok:
            return (
                f"{self.name}: minimum stiffness {self.stiffness_min:.4g} {u} holds the gravity "
                f"stiffness {self.gravity_stiffness:.4g} {u}"
            )
        return (
            f"{self.name}: minimum stiffness {self.stiffness_min:.4g} {u} is below the gravity "
            f"stiffness {self.gravity_stiffness:.4g} {u}"
        )


@dataclass(frozen=True)
class ConditionReport:
    """The estimated constants of (7), (8), per-joint findings and the gain bound of footnote 6.

    Attributes:
        alpha1: Estimated min of λ_min(∂²U/∂q²) [N m/rad]; (7) needs it > 0.
        alpha2: Estimated max of λ_max(∂²U/∂q²) [N m/rad] (the contraction constant of (45)).
        alpha3: Max spring stiffness, bound of ‖∂²U/∂q∂θ‖ [N m/rad].
        alpha4: Min spring stiffness, the smallest singular value of ∂²U/∂q∂θ [N m/rad].
        joints: Per-joint findings.
        worst_q: The configuration [rad] where λ_min(∂²U/∂q²) was smallest.
        worst_direction: Its eigenvector (which joints the weakest mode moves).
        gain_bound: Scalar K_P [N m/rad] above which the motor PD (65) is stable by
            footnote 6 (inf when (7) fails).
        samples: Number of configurations evaluated.
        unactuated: Joints without a motor (``motor: false``): their column of ∂²U/∂q∂θ is zero.
        stiffness_joints: Joints with a stiffness motor or a pair: their stiffness bounds are taken over the whole
            range of σ as well, ∂²U/∂q∂θ (n × m) has one row per joint with one or two entries (α₃, α₄: the largest
            and smallest row norm, its singular values), and Φ(θ) = (q̄(θ), s(θ)) is checked.
        diffeomorphism_margin: The smallest |det| [N m/rad] over the sampled range of a joint's block of
            (∂²U/∂q∂θ; ∂s/∂θ): the stacked Jacobian (J_q̄; ∂s/∂θ) is nonsingular everywhere (Φ a local diffeomorphism at every θ) when it is
            > 0 and (7) holds (NaN with one motor per joint, where it is (8)).
        unbounded: Stiffness joints whose σ range is unbounded on a side (sampled σ₀ ± 1 rad there).
    """

    alpha1: float
    alpha2: float
    alpha3: float
    alpha4: float
    joints: tuple[JointCondition, ...]
    worst_q: FloatArray
    worst_direction: FloatArray
    gain_bound: float
    samples: int
    unactuated: tuple[str, ...] = ()
    stiffness_joints: tuple[str, ...] = ()
    diffeomorphism_margin: float = math.nan
    unbounded: tuple[str, ...] = ()

    @property
    def diffeomorphism(self) -> bool:
        """Φ(θ) = (q̄(θ), s(θ)) has a nonsingular Jacobian [J_q̄; ∂s/∂θ] over the range (with one motor per joint: (8))."""
        if not self.stiffness_joints:
            return self.condition8
        return self.condition7 and self.diffeomorphism_margin > 0.0

    @property
    def unit(self) -> str:
        """The unit of α₁…α₄ and the gain bound: ``"N m/rad"``, ``"N/m"`` (every joint prismatic),
        or ``"SI"`` for an arm with both kinds (N m/rad on revolute rows, N/m on prismatic ones)."""
        units = {j.unit for j in self.joints}
        return units.pop() if len(units) == 1 else "SI"

    @property
    def condition7(self) -> bool:
        """(7): the springs hold the arm: ∂²U/∂q² positive definite over the range (α₁ > 0)."""
        return self.alpha1 > 0.0 and all(j.ok for j in self.joints)

    @property
    def condition8(self) -> bool:
        """(8): ∂²U/∂q∂θ bounded and nonsingular (α₃ < ∞, α₄ > 0)."""
        return self.alpha4 > 0.0 and math.isfinite(self.alpha3)

    @property
    def ok(self) -> bool:
        """Both conditions hold: q̄(θ) is a global diffeomorphism and (66) stabilises any q_d (with stiffness
        motors or pairs also Φ(θ) = (q̄(θ), s(θ)) a diffeomorphism)."""
        return self.condition7 and self.condition8 and (not self.stiffness_joints or self.diffeomorphism)

    def messages(self) -> list[str]:
        """The findings, one line each, failures first."""
        out = [j.message() for j in self.joints if not j.ok]
        if all(j.ok for j in self.joints) and self.alpha1 <= 0.0:
            d = np.abs(self.worst_direction)
            names = [self.joints[i].name for i in np.argsort(-d)[:3] if d[i] > 0.2]
            q = ", ".join(f"{x:.3g}" for x in self.worst_q)
            out.append(
                f"coupled gravity stiffness beats the springs at q = [{q}] rad: the smallest "
                f"eigenvalue of K + dg/dq is {self.alpha1:.4g} {self.unit} (mode moving {', '.join(names)})"
            )
        for name in self.unactuated:
            out.append(
                f"{name}: no motor: θ cannot move this spring, so ∂²U/∂q∂θ is singular and the joint "
                "cannot be placed independently of the others (8)"
            )
        if not self.condition8 and not self.unactuated:
            out.append(f"condition (8) fails: the smallest spring stiffness is {self.alpha4:.4g} {self.unit}")
        for name in self.unbounded:
            out.append(f"{name}: the range of sigma is unbounded: sampled {UNBOUNDED_SPAN:g} rad past the initial sigma "
                       "there (give the motors a range for a verdict over all of it)")
        if self.stiffness_joints:
            joined = ", ".join(self.stiffness_joints)
            if self.diffeomorphism:
                out.append(f"Phi(theta) = (qbar, s) is a diffeomorphism over the range: [J_qbar; ds/dtheta] nonsingular "
                           f"(smallest block determinant {self.diffeomorphism_margin:.4g} {self.unit}; joints {joined})")
            else:
                out.append(f"Phi(theta) = (qbar, s) is not shown a diffeomorphism: the smallest block determinant of "
                           f"[d2U/dq dtheta; ds/dtheta] is {self.diffeomorphism_margin:.4g} {self.unit}"
                           + ("" if self.condition7 else " and (7) fails") + f" (joints {joined})")
        out.extend(j.message() for j in self.joints if j.ok)
        return out

    def __str__(self) -> str:
        return self.format()

    def format(self, local_bound: tuple[FloatArray, float | str] | None = None) -> str:
        """The report as printed (``str(report)``), the two gain bounds of the motor PD (65) told apart.

        ``gain_bound`` is global and conservative: footnote 6's α₃²/α₁ − α₄ [N m/rad] with α₁, α₃
        each at its worst over the whole range, so (65) is stable above it at every q_d.
        ``local_bound`` = (q_d [rad], bound [N m/rad] or why there is none) adds the bound at one
        target, ``MotorPDController.minimum_gain()``, which can be far lower (29.8 against
        1.7·10⁴ N m/rad on the Panda at its ready pose). With stiffness motors or motor pairs the global
        bound is not computed (one line says so); the local one is at the initial σ and K_S = 1.
        """
        verdict = "hold" if self.ok else "FAIL"
        u = self.unit
        lines = [
            f"conditions (7), (8): {verdict} ({self.samples} configurations sampled)",
            f"  alpha1 = {self.alpha1:.4g} {u}  (7): min eigenvalue of K + dg/dq, needs > 0",
            f"  alpha2 = {self.alpha2:.4g} {u}  (7): max eigenvalue of K + dg/dq",
            f"  alpha3 = {self.alpha3:.4g} {u}  (8): max spring stiffness",
            f"  alpha4 = {self.alpha4:.4g} {u}  (8): min spring stiffness, needs > 0",
        ]
        if self.stiffness_joints:  # m > n: footnote 6's global bound is for one motor per joint
            lines.append(
                "  motor PD (65) gain bound, global: not computed for robots with stiffness motors or motor pairs (joints "
                f"{', '.join(self.stiffness_joints)}); the generalised (66) needs no gain bound"
            )
            at_s = " with s_d the initial sigma and K_S = 1 N m/rad (it depends on both)"
        else:
            lines.append(
                "  motor PD (65) gain bound, global (footnote 6: alpha3^2/alpha1 - alpha4 over the whole range, "
                "conservative; stable above it at every q_d): "
                + (f"K_P > {self.gain_bound:.4g} {u}" if math.isfinite(self.gain_bound) else "none, (7) or (8) fails")
            )
            at_s = ""
        if local_bound is None:
            lines.append("  motor PD (65) gain bound at one q_d (the Hessian of V_P1 at x_d): "
                         "MotorPDController(robot, kp, kd, q_des).minimum_gain()")
        else:
            q_des, bound = local_bound
            at = ", ".join(f"{x:.4g}" for x in np.asarray(q_des, dtype=float))
            value = (bound if isinstance(bound, str) else
                     f"K_P > {bound:.4g} {u}" if math.isfinite(bound) else
                     "none, K + dg/dq is not positive definite there" if not self.stiffness_joints else
                     "none, K + dg/dq or the stiffness coordinates' block with K_S is not positive definite there")
            lines.append(f"  motor PD (65) gain bound at q_d = [{at}] rad{at_s} (minimum_gain(): the Hessian of V_P1 at x_d): {value}")
        if u == "SI":
            lines.insert(1, "  units: N m/rad on revolute joints, N/m on prismatic ones")
        lines += [f"  {m}" for m in self.messages()]
        return "\n".join(lines)


MIN_SAMPLES = 32
"""Fewest sampled configurations :func:`check_conditions` accepts."""


def check_samples(samples: object) -> None:
    """Refuse a sample count too small to support a verdict on (7) and (8)."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < MIN_SAMPLES:
        raise VsaPinError(
            f"samples must be a whole number of at least {MIN_SAMPLES} configurations (got {samples!r}): "
            "fewer cannot support a verdict on (7) and (8) over the joint range"
        )


def check_conditions(
    robot: VSARobot,
    samples: int = 400,
    refine: int = 4,
    seed: int = 0,
) -> ConditionReport:
    """Estimate α₁…α₄ of (7), (8) at ``robot.sigma`` and report per joint (see the module doc).

    Args:
        robot: The robot, at its current σ.
        samples: Random configurations sampled over the joint range.
        refine: Number of worst samples refined by a local minimisation.
        seed: Seed of the sampling.
    """
    kmin, kmax = robot.spring_bank().stiffness_bounds(np.asarray(robot.max_deflection))
    rows = None
    if robot.has_stiffness_motors:
        kmin, kmax, rows = _many_motor_bounds(robot, np.array(kmin, dtype=float), np.array(kmax, dtype=float))
    lo, hi = robot.sampling_range()
    check_samples(samples)
    Q = np.vstack([0.5 * (lo + hi), robot.sample_configurations(samples, np.random.default_rng(seed))])
    model, data = robot.model, robot.data

    def hessian_g(q: FloatArray) -> FloatArray:
        G = pin.computeGeneralizedGravityDerivatives(model, data, robot.configuration(q))
        return 0.5 * (G + G.T)

    Gs = np.stack([hessian_g(q) for q in Q])
    Kmin, Kmax = np.diag(kmin), np.diag(kmax)
    lam_min = np.linalg.eigvalsh(Gs + Kmin)[:, 0]
    lam_max = np.linalg.eigvalsh(Gs + Kmax)[:, -1]
    grav = np.max(-np.diagonal(Gs, axis1=1, axis2=2), axis=0)

    def weakest(q: FloatArray) -> float:
        return float(np.linalg.eigvalsh(hessian_g(np.clip(q, lo, hi)) + Kmin)[0])

    def strongest(q: FloatArray) -> float:
        return -float(np.linalg.eigvalsh(hessian_g(np.clip(q, lo, hi)) + Kmax)[-1])

    from scipy.optimize import minimize  # here: importing it costs 0.3 s at start-up

    bounds = list(zip(lo, hi))
    opts = {"maxiter": 50}
    best_q, alpha1 = Q[int(np.argmin(lam_min))], float(lam_min.min())
    for i in np.argsort(lam_min)[:refine]:
        r = minimize(weakest, Q[i], method="L-BFGS-B", bounds=bounds, options=opts)
        if r.fun < alpha1:
            best_q, alpha1 = np.clip(r.x, lo, hi), float(r.fun)
    alpha2 = float(lam_max.max())
    for i in np.argsort(-lam_max)[:refine]:
        r = minimize(strongest, Q[i], method="L-BFGS-B", bounds=bounds, options=opts)
        alpha2 = max(alpha2, -float(r.fun))
    G_worst = hessian_g(best_q)
    grav = np.maximum(grav, -np.diagonal(G_worst))
    direction = np.linalg.eigh(G_worst + Kmin)[1][:, 0]
    joints = tuple(
        JointCondition(name, float(a), float(b), float(max(0.0, g)), _unit(kind))
        for name, a, b, g, kind in zip(robot.joint_names, kmin, kmax, grav, robot.joint_kinds)
    )
    actuated = np.asarray(robot.actuated)
    # ∂²U/∂q∂θ = −K restricted to the driven joints: its smallest singular value is α₄
    alpha3 = float(kmax.max())
    alpha4 = float(kmin.min()) if actuated.all() else 0.0
    extra: dict[str, object] = {}
    if rows is not None:  # rows on disjoint columns: the singular values are the row norms
        row_min, row_max, det_min, unbounded = rows
        alpha3 = float(row_max.max())
        alpha4 = float(row_min.min()) if actuated.all() else 0.0
        extra = {
            "stiffness_joints": tuple(robot.joint_names[i] for i in robot.stiffness_joints),
            "diffeomorphism_margin": float(det_min.min()) if actuated.all() else 0.0,
            "unbounded": unbounded,
        }
    gain = alpha3**2 / alpha1 - alpha4 if alpha1 > 0 and alpha4 > 0 else math.inf
    return ConditionReport(
        alpha1=alpha1,
        alpha2=alpha2,
        alpha3=alpha3,
        alpha4=alpha4,
        joints=joints,
        worst_q=best_q,
        worst_direction=direction,
        gain_bound=float(max(gain, 0.0)),
        samples=len(Q),
        unactuated=tuple(robot.motor_names[i] for i, a in enumerate(actuated) if not a),
        **extra,  # type: ignore[arg-type]
    )


def _many_motor_bounds(
    robot: VSARobot, kmin: FloatArray, kmax: FloatArray
) -> tuple[FloatArray, FloatArray, tuple[FloatArray, FloatArray, FloatArray, tuple[str, ...]]]:
    """Per joint, the stiffness bounds over |φ| ≤ max_deflection and (for a stiffness motor or a pair) the whole
    σ range; the smallest and largest norm of its row of ∂²U/∂q∂θ; the smallest |det| of its block of
    [∂²U/∂q∂θ; ∂s/∂θ] (sampled on a grid of φ and σ)."""
    from ..model.springs.tension import tendon

    el = robot._elastic
    row_min, row_max, det_min = kmin.copy(), kmax.copy(), kmin.copy()
    unbounded: list[str] = []
    for c, i in enumerate(robot.stiffness_joints):
        lo, hi = float(robot.stiffness_lower[c]), float(robot.stiffness_upper[c])
        s0 = float(robot.sigma[i])
        if not (math.isfinite(lo) and math.isfinite(hi)):
            unbounded.append(robot.joint_names[i])
        lo = lo if math.isfinite(lo) else s0 - UNBOUNDED_SPAN
        hi = hi if math.isfinite(hi) else s0 + UNBOUNDED_SPAN
        d = float(robot.max_deflection[i])
        phi, sig = np.meshgrid(np.linspace(-d, d, SIGMA_SAMPLES), np.linspace(lo, hi, SIGMA_SAMPLES))
        phi_a, phi_b = phi + sig, phi - sig  # both kinds: the strands at θ ± σ about the position coordinate
        if el.tension[c]:
            ka, kb = tendon(el.k[c], phi_a, 1.0)[1], tendon(el.k[c], phi_b, -1.0)[1]
        else:
            ka, kb = el.k[c] * el.a[c] * np.cosh(el.a[c] * phi_a), el.k[c] * el.a[c] * np.cosh(el.a[c] * phi_b)
        k = ka + kb
        kmin[i], kmax[i] = float(k.min()), float(k.max())
        if robot.joints[i].kind == "stiffness_motor":  # row (−(k_a + k_b), −(k_a − k_b)); s row (0, 1)
            norm, det = np.hypot(ka + kb, ka - kb), ka + kb
        else:  # row (−k_a, −k_b); s row (½, −½)
            norm, det = np.hypot(ka, kb), 0.5 * (ka + kb)
        row_min[i], row_max[i], det_min[i] = float(norm.min()), float(norm.max()), float(np.abs(det).min())
    return kmin, kmax, (row_min, row_max, det_min, tuple(unbounded))


def diffeomorphism_margin(robot: VSARobot, theta: object) -> float:
    """The smallest singular value of [J_q̄; ∂s/∂θ] (m × m) at motor positions θ [rad]: > 0 where
    Φ(θ) = (q̄(θ), s(θ)) is a local diffeomorphism (the local claim at θ_d); J_q̄ alone (n × n) with one motor per joint."""
    from .equilibrium import solve_qbar

    result = solve_qbar(robot, theta)  # type: ignore[arg-type]
    J = result.jacobian
    if J is None:
        return 0.0
    stacked = np.vstack([J, robot.stiffness_map]) if robot.has_stiffness_motors else J
    return float(np.linalg.svd(stacked, compute_uv=False).min())
