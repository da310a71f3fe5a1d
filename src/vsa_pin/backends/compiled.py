"""The compiled backend: the hot loops in ``vsa_pin._kernel`` (C++ on Eigen, its own rigid-body recursions).

Each class here forwards to its kernel twin, which repeats the Python backend
(:mod:`vsa_pin.backends.python`) operation for operation; the kernel is built for the
robot, and checked against Pinocchio, by :func:`vsa_pin.native.build_kernel`.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ..exceptions import NativeUnavailable
from .native import INSTALL_HINT, build_kernel, cartesian_task, load_kernel, set_contacts, set_springs
from .base import Backend, Integrator, LoopLaw, LoopStatus, QbarSolver
from .python import PythonQbarSolver

__all__ = ["CompiledBackend", "CompiledIntegrator", "CompiledQbarSolver"]

FloatArray = NDArray[np.float64]


class CompiledQbarSolver(QbarSolver):
    """The kernel's Newton solver of (61) and (66) (``_kernel.QbarSolver``)."""

    def __init__(self, kernel: Any) -> None:
        self.raw = load_kernel().QbarSolver(kernel)

    def __getattr__(self, name: str) -> Any:
        """The results of the last solve (``q``, ``theta``, ``residual``, …) are the kernel solver's."""
        if name == "raw":  # not set yet: no kernel solver to ask
            raise AttributeError(name)
        return getattr(self.raw, name)

    def results(self) -> tuple[Any, ...]:
        r = self.raw  # read straight from the kernel solver: this runs once per solve
        return r.q, r.iterations, r.residual, r.converged, r.theta, r.factor, r.stiffness, r.gravity, r.threshold, r.scale

    def solve(self, theta: FloatArray, q0: FloatArray, tol: float, rtol: float, max_iter: int) -> tuple[int, float]:
        return self.raw.solve(theta, q0, tol, rtol, max_iter)

    def link_side(
        self, theta: FloatArray, dtheta: FloatArray, q_des: FloatArray, kp: Any, kd: Any, tol: float, rtol: float,
        max_iter: int, s_des: FloatArray | None = None, ks: FloatArray | None = None,
    ) -> tuple[FloatArray, int, float]:
        if s_des is not None and ks is not None:  # the generalised (66): m > n motors
            return self.raw.link_side_many(
                theta, dtheta, q_des, kp.matrix, kd.matrix, np.ascontiguousarray(s_des, dtype=float),
                np.ascontiguousarray(ks, dtype=float), tol, rtol, max_iter,
            )
        return self.raw.link_side(theta, dtheta, q_des, kp.matrix, kd.matrix, tol, rtol, max_iter)

    def forget(self) -> None:
        self.raw.forget()


class CompiledIntegrator(Integrator):
    """The kernel's RK4 integrator of the plant (``_kernel.Integrator``)."""

    def __init__(self, kernel: Any) -> None:
        self.raw = load_kernel().Integrator(kernel)

    def rhs(self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None) -> FloatArray:
        return self.raw.rhs(x, tm_b, tau_ext)

    def fixed(self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None, h: float, substeps: int) -> FloatArray:
        return self.raw.fixed(x, tm_b, tau_ext, h, substeps)

    def adaptive(
        self, x: FloatArray, tm_b: FloatArray, tau_ext: FloatArray | None, dt: float, h: float, atol: float, rtol: float,
        budget: int,
    ) -> tuple[FloatArray, float, int, int, float]:
        return self.raw.adaptive(x, tm_b, tau_ext, dt, h, atol, rtol, budget)

    def forget(self) -> None:
        self.raw.forget()

    def hold(self, held: Any) -> None:
        self.raw.hold(np.ascontiguousarray(held, dtype=bool))


class CompiledBackend(Backend):
    """The robot rebuilt in the compiled kernel; raises :class:`~vsa_pin.NativeUnavailable` if it cannot be."""

    name = "native"
    fuses_loop = True

    def __init__(self, robot: Any) -> None:
        statuses = dict(load_kernel().LOOP_STATUS)
        if statuses != {s.name: s.value for s in LoopStatus}:
            raise NativeUnavailable(f"vsa_pin._kernel has other loop statuses ({statuses}); {INSTALL_HINT}")
        self.robot = robot
        self.kernel = build_kernel(robot)

    def springs_changed(self, bank: Any) -> None:
        robot = self.robot  # the joints with a stiffness motor or a pair keep their springs in the motor layout
        set_springs(self.kernel, bank, robot.stiffness_joints if getattr(robot, "has_stiffness_motors", False) else ())

    def contacts_changed(self, model: Any) -> None:
        set_contacts(self.kernel, model)

    def contact_rows(self, model: Any, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        if model.empty:  # nothing can touch (an arm without collision shapes): the kernel holds no object, the rows still do
            m, k = len(x), len(model.objects)
            return np.zeros((m, k, 3)), np.full((m, k, 3), np.nan), np.zeros((m, k)), np.zeros(m)
        force, point, depth, energy = self.kernel.contact_rows(np.ascontiguousarray(x, dtype=float))
        rot, trans = np.asarray(model.base.rotation), np.asarray(model.base.translation)
        return force @ rot.T, point @ rot.T + trans, depth, energy  # base frame → world

    def qbar_solver(self, bank: Any = None) -> QbarSolver:
        if bank is not None and bank is not self.robot.spring_bank():  # springs at another σ: the reference solver
            return PythonQbarSolver(self.robot, bank)
        return CompiledQbarSolver(self.kernel)

    def integrator(self) -> CompiledIntegrator:
        return CompiledIntegrator(self.kernel)

    def link_energies(self, q: FloatArray, dq: FloatArray | None) -> tuple[FloatArray | None, FloatArray]:
        q = np.ascontiguousarray(q, dtype=float)
        kin, v_g = self.kernel.link_energies(q, q if dq is None else np.ascontiguousarray(dq, dtype=float))
        return (None if dq is None else kin), v_g

    def make_law(self, law: LoopLaw) -> Any:
        k, s, n, m = load_kernel(), law.setting, self.robot.nq, self.robot.nm
        if law.kind == "link_side":
            solver = cast(CompiledQbarSolver, s["solver"]).raw
            many = {"s_des": _rows(s["s_des"]), "ks": _rows(s["ks"])} if m > n else {}
            return k.LinkSideLaw(solver, _rows(s["q_des"]), s["kp"], s["kd"], s["tol"], s["rtol"], s["max_iter"], **many)
        if law.kind == "motor_pd":
            return k.MotorPDLaw(n, _rows(s["g_des"]), _rows(s["theta_des"]), s["kp"], s["kd"], m)
        if law.kind == "link_pd":
            return k.LinkPDLaw(self.kernel, _rows(s["q_des"]), s["kp"], s["kd"])
        if law.kind == "cartesian":
            task = cartesian_task(self.kernel, s["task"])
            return k.CartesianLaw(cast(CompiledQbarSolver, s["solver"]).raw, task, s["kd"], s["tol"], s["rtol"], s["max_iter"])
        if law.kind == "link_damping":
            core = k.LinkDamping(self.kernel, _rows(s["damping"]), _rows(s["inv_b_eta"]))
            return k.LinkDampingLaw(self.make_law(s["inner"]), core)
        if law.kind == "python":
            return k.PythonLaw(n, s["command"], m)
        raise NotImplementedError(f"the compiled loop has no law {law.kind!r}")

    def run_loop(
        self, plant: Any, law: Any, cycles: int, t0: float, tau_ext: FloatArray | None, ratio: FloatArray | None,
        logs: tuple[FloatArray, ...], row: int, sensors: Any = None, contact: Any = None,
    ) -> tuple[int, LoopStatus]:
        x_log, u_log, tm_log, qb_log = logs
        raw: Any = plant.stepper.raw
        rows = None
        if contact is not None and not contact[0].empty:
            rows = contact[1]
            rows[4][row : row + cycles] = False
        done, x, h, accepted, rejected, code = raw.run_loop(
            law=law, x0=plant.x, cycles=cycles, period=plant.dt, t0=t0, tau_ext=tau_ext, ratio=ratio,
            adaptive=plant.integrator == "adaptive", h=plant.substep, substeps=plant.fixed_substeps, atol=plant.atol,
            rtol=plant.rtol, budget=plant.step_budget, limit=plant.deflection_limits, over=plant.past_limit, x_log=x_log,
            u_log=u_log, tau_m_log=tm_log, qbar_log=qb_log, row=row,
            sensors=None if sensors is None else sensors.kernel_setting(row, cycles), contact_log=rows,
        )
        if rows is not None:  # the rows it filled, base frame → world (as contact_rows)
            at = np.flatnonzero(rows[4][row : row + done]) + row
            rot, trans = np.asarray(contact[0].base.rotation), np.asarray(contact[0].base.translation)
            rows[0][at] = rows[0][at] @ rot.T
            rows[1][at] = rows[1][at] @ rot.T + trans
        status = LoopStatus(code)
        stepped = done - 1 if status in (LoopStatus.NON_FINITE, LoopStatus.DEFLECTION_LIMIT, LoopStatus.STEP_BUDGET) else done
        plant.take_state(x, h, accepted, rejected, stepped, raw.held())
        return done, status


def _rows(a: Any) -> FloatArray:
    """A setting as the kernel reads it: one C-ordered row of values, or one row per cycle."""
    return np.ascontiguousarray(a, dtype=float)
