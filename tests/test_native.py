"""The compiled kernel against the pure-Python code it replaces, and against Pinocchio itself.

Skipped, visibly, where vsa_pin was installed without its kernel; CI sets
VSA_PIN_REQUIRE_NATIVE=1 so that a missing kernel fails there instead.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

import vsa_pin
from vsa_pin import controllers as C
from vsa_pin.backends import LoopStatus
from vsa_pin.native import NativeUnavailable, load_kernel
from vsa_pin.plant import DeflectionLimitWarning

from .helpers import DATA, ROBOTS, ROOT, pendulum, random_configurations

try:
    load_kernel()
    HAVE_KERNEL = True
except NativeUnavailable as e:
    if os.environ.get("VSA_PIN_REQUIRE_NATIVE"):
        raise RuntimeError(f"VSA_PIN_REQUIRE_NATIVE is set but {e}") from None
    HAVE_KERNEL = False

pytestmark = pytest.mark.skipif(not HAVE_KERNEL, reason="vsa_pin._kernel was not built (pure-Python install)")

SPECS = sorted(p.stem for p in ROBOTS.glob("*.yaml")) + ["panda_mixed"]
Q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])


def _pair(name: str) -> tuple[vsa_pin.VSARobot, vsa_pin.VSARobot]:
    path = (DATA if name == "panda_mixed" else ROBOTS) / f"{name}.yaml"
    return vsa_pin.load_robot(path), vsa_pin.load_robot(path, native=False)


@pytest.mark.parametrize("name", SPECS)
def test_rebuilt_model_matches_pinocchio(name: str, rng: np.random.Generator) -> None:
    """The kernel's rebuilt model gives Pinocchio's g(q), ABA and energies on every shipped spec (those with stiffness motors or pairs too)."""
    robot, _ = _pair(name)
    assert robot.backend == "native"
    k = robot.kernel
    Q = random_configurations(robot, 5, rng, margin=0.0)
    DQ = rng.normal(size=Q.shape)
    kin, pot = k.link_energies(Q, DQ)
    for q, dq, t, v in zip(Q, DQ, kin, pot):
        tau = rng.normal(size=robot.nq)
        scale = 1.0 + np.abs(robot.gravity(q)).max()
        assert np.allclose(k.gravity(q), robot.gravity(q), rtol=0, atol=1e-12 * scale)
        a_ref = robot.link_acceleration(q, dq, tau)
        assert np.allclose(k.aba(q, dq, tau), a_ref, rtol=1e-10, atol=1e-9)
        assert t == pytest.approx(robot.kinetic_energy(q, dq), rel=1e-12, abs=1e-12)
        assert v == pytest.approx(robot.gravity_potential(q), rel=1e-12, abs=1e-12)


EVERY_JOINT = {"urdf": "every_joint.urdf", "defaults": {"motor_inertia": 0.2, "link_damping": 0.1,
                                                       "spring": {"type": "linear", "stiffness": 400.0}}}
"""A branching tree of every joint kind the kernel builds (tests/data/every_joint.urdf)."""


def _close(got: Any, ref: Any, tol: float = 1e-12) -> bool:
    """got equals ref to tol, relative to ref's largest entry (and absolute below 1)."""
    ref = np.asarray(ref)
    return bool(np.allclose(got, ref, rtol=0, atol=tol * (1.0 + np.max(np.abs(ref)))))


def test_rigid_body_algorithms_match_pinocchio_on_every_joint_kind(rng: np.random.Generator) -> None:
    """On a branching tree of every joint kind (revolute, continuous, prismatic; x, y, z, negative and skew axes; two chains from the base) with armature, the kernel's kinematics, ABA (with joint wrenches too), g, ∂g/∂q, energies and frame Jacobian equal Pinocchio's to 1e-12, q⃛ to 1e-10."""
    from vsa_pin.native import build_kernel

    robot = vsa_pin.VSARobot.from_dict(EVERY_JOINT, base_dir=DATA, native=True)
    assert set(robot.joint_kinds) == {"revolute", "continuous", "prismatic"} and list(robot.model.parents).count(0) == 3
    model = robot.model
    model.armature = np.linspace(0.01, 0.08, robot.nq)  # rotor inertia on the joints' diagonal of M
    k, data, n = build_kernel(robot), model.createData(), robot.nq
    probe = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.5, 0.9), np.array([0.05, -0.02, 0.1]))
    joint = model.getJointId("spin_skew")
    twin = pin.Model(model)  # the Python model with the same frames: one on a skew continuous joint, one on the base
    frames = [(k.add_frame(name, j, probe.homogeneous), twin.addFrame(pin.Frame(name, j, probe, pin.FrameType.OP_FRAME)))
              for name, j in (("probe", joint), ("ground", 0))]
    twin_data = twin.createData()
    for q in robot.sample_configurations(5, rng):
        qc, dq = robot.configuration(q), rng.normal(size=n)
        tau, tau_dot = 10.0 * rng.normal(size=n), 100.0 * rng.normal(size=n)
        pin.forwardKinematics(model, data, qc, dq)
        R, p, v, w = k.kinematics(q, dq)
        for i in range(model.njoints):
            twist = data.oMi[i].act(data.v[i])  # in the base frame, at its origin
            assert _close(R[i], data.oMi[i].rotation) and _close(p[i], data.oMi[i].translation), i
            assert _close(v[i], twist.linear) and _close(w[i], twist.angular), i
        assert _close(k.aba(q, dq, tau), pin.aba(model, data, qc, dq, tau))
        wrench = rng.normal(size=(model.njoints, 6))
        wrench[0] = 0.0
        pin.forwardKinematics(model, data, qc, dq)
        fext = [pin.Force.Zero()] + [data.oMi[i].actInv(pin.Force(wrench[i, :3], wrench[i, 3:])) for i in range(1, model.njoints)]
        assert _close(k.aba_with_wrenches(q, dq, tau, wrench), pin.aba(model, data, qc, dq, tau, fext))
        g, G = k.gravity_derivative(q)
        g_ref = pin.computeGeneralizedGravity(model, data, qc)
        assert _close(g, g_ref) and _close(k.gravity(q), g_ref)
        assert _close(G, pin.computeGeneralizedGravityDerivatives(model, data, qc))
        (kinetic,), (potential,) = k.link_energies(q[None], dq[None])
        mass = pin.crba(model, data, qc)  # pin.computeKineticEnergy leaves out a skew revolute joint's armature (pin 4.1)
        assert _close(kinetic, 0.5 * dq @ (np.triu(mass) + np.triu(mass, 1).T) @ dq)
        assert _close(potential, pin.computePotentialEnergy(model, data, qc))
        ddq, dddq = k.link_jerk(q, dq, tau, tau_dot)
        pin.computeABADerivatives(model, data, qc, dq, tau)
        minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
        assert _close(ddq, data.ddq) and _close(dddq, data.ddq_dq @ dq + data.ddq_dv @ data.ddq + minv @ tau_dot, 1e-10)
        pin.computeJointJacobians(twin, twin_data, qc)
        pin.framesForwardKinematics(twin, twin_data, qc)
        for frame, twin_frame in frames:
            H, J = k.frame_jacobian(frame, q)
            assert _close(H, twin_data.oMf[twin_frame].homogeneous)
            assert _close(J, pin.getFrameJacobian(twin, twin_data, twin_frame, pin.ReferenceFrame.LOCAL))
    with pytest.raises(IndexError, match="no frame 9"):
        k.frame_jacobian(9, q)


@pytest.mark.parametrize("name", ["panda_mixed", "vsa_arm2", "acrobot", "kinova"])
def test_kernel_springs_match_python(name: str, rng: np.random.Generator) -> None:
    """ψ and ∂ψ/∂φ of every spring type (linear, progressive, antagonistic, table, passive) agree to rounding."""
    robot, _ = _pair(name)
    lo, hi = robot.springs.springs[0].sigma_range()
    for sigma in (None, 0.5 * (max(lo, -0.1) + min(hi, 0.1))):
        if sigma is not None:
            robot.sigma = np.full(robot.nq, sigma) if np.isfinite(lo) else robot.sigma
        bank = robot.spring_bank()
        for scale in (0.01, 0.1, 1.0, 10.0):  # inside and past the tables
            phi = scale * rng.normal(size=robot.nq)
            tau, k = robot.kernel.springs(phi)
            tau_ref, k_ref = bank.evaluate(phi)
            assert np.allclose(tau, tau_ref, rtol=1e-13, atol=1e-12)
            assert np.allclose(k, k_ref, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("name", ["panda", "panda_mixed", "kinova", "vsa_arm2", "so101"])
def test_qbar_native_equals_python(name: str, rng: np.random.Generator) -> None:
    """solve_qbar: same q̄, iterations, g(q̄) and J_q̄ from the kernel as from Python."""
    robot, pure = _pair(name)
    for q in random_configurations(pure, 4, rng, margin=0.2):
        theta = pure.motor_position_for(q) + 0.02 * rng.normal(size=pure.nq)
        a, b = vsa_pin.solve_qbar(robot, theta), vsa_pin.solve_qbar(pure, theta)
        assert a.iterations == b.iterations and a.converged and b.converged
        assert np.allclose(a.q, b.q, rtol=0, atol=1e-12)
        assert np.allclose(a.gravity, b.gravity, rtol=0, atol=1e-9)
        assert np.allclose(a.jacobian, b.jacobian, rtol=0, atol=1e-10)
        warm_a = vsa_pin.solve_qbar(robot, theta + 1e-3, q0=a)
        warm_b = vsa_pin.solve_qbar(pure, theta + 1e-3, q0=b)
        assert warm_a.iterations == warm_b.iterations and np.allclose(warm_a.q, warm_b.q, atol=1e-12)


BRANCHED_URDF = """<?xml version="1.0"?>
<robot name="branched">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 0.05 0.3"/><mass value="2.0"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.01"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.0 0.2 0.1"/><mass value="1.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.3 0.0 -0.1"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="d"><inertial><origin xyz="0.1 0.1 0.2"/><mass value="0.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="turn" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 0 0.2" rpy="0.3 0 0"/>
    <axis xyz="0.6 0 0.8"/><limit lower="-2" upper="2" effort="100" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/><origin xyz="0.2 0 0.4" rpy="0 0.5 0.2"/>
    <axis xyz="0 0.6 0.8"/><limit lower="-0.5" upper="0.5" effort="100" velocity="1"/></joint>
  <joint name="spin" type="continuous"><parent link="a"/><child link="c"/><origin xyz="0 0.3 0.1" rpy="0 0 0.4"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="tip" type="revolute"><parent link="c"/><child link="d"/><origin xyz="0.4 0 0" rpy="0.2 0.1 0"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="100" velocity="1"/></joint>
</robot>
"""


def test_qbar_factor_holds_pinocchio_gravity_derivative_on_a_branched_arm(tmp_path: Path, rng: np.random.Generator) -> None:
    """The kernel's q̄ solve keeps g(q̄) and the factor of ∂g/∂q + K of Pinocchio's algorithms (revolute, unaligned, prismatic, continuous joints on two branches)."""
    (tmp_path / "branched.urdf").write_text(BRANCHED_URDF)
    spec = {"urdf": "branched.urdf", "defaults": {"motor_inertia": 0.05, "spring": {"type": "linear", "stiffness": 400.0}}}
    robot = vsa_pin.VSARobot.from_dict(spec, base_dir=tmp_path)
    assert robot.backend == "native" and list(robot.model.parents) == [0, 0, 1, 1, 3]
    solver = load_kernel().QbarSolver(robot.kernel)
    data = robot.model.createData()
    for q in random_configurations(robot, 5, rng, margin=0.1):
        theta = robot.motor_position_for(q) + 0.05 * rng.normal(size=robot.nq)
        solver.solve(theta, q, 1e-10, 0.0, 50)
        assert solver.converged and solver.has_factor
        qc = robot.configuration(solver.q)
        g = pin.computeGeneralizedGravity(robot.model, data, qc)
        dg = pin.computeGeneralizedGravityDerivatives(robot.model, data, qc)
        assert np.abs(dg).max() > 1.0  # every kind of joint loads the others
        U = solver.factor
        assert np.allclose(solver.gravity, g, rtol=0, atol=1e-12 * (1.0 + np.abs(g).max()))
        assert np.allclose(U.T @ U - np.diag(solver.stiffness), dg, rtol=0, atol=1e-11 * (1.0 + np.abs(dg).max()))


def test_link_side_compute_native_equals_python(rng: np.random.Generator) -> None:
    """(66) with a full K_P matrix: u, q̄ and e from the one-call kernel path equal the Python path."""
    robot, pure = _pair("panda")
    A = rng.normal(size=(7, 7))
    kp = 5.0 * np.eye(7) + A @ A.T
    ctrls = [C.LinkSideController(r, kp, 2.0, Q0) for r in (robot, pure)]
    q = Q0.copy()
    for _ in range(20):
        q = q + 0.01 * rng.normal(size=7)
        s = vsa_pin.State(0.0, q, np.zeros(7), pure.motor_position_for(q), rng.normal(size=7))
        u_a, u_b = (c.compute(s) for c in ctrls)
        assert np.allclose(u_a, u_b, rtol=0, atol=1e-9)
        assert np.allclose(ctrls[0].error(), ctrls[1].error(), atol=1e-12)
        assert ctrls[0].last.iterations == ctrls[1].last.iterations


def test_link_side_native_raises_when_qbar_fails() -> None:
    """A q̄ solve that cannot reach its tolerance raises ConvergenceError with the same message in both paths."""
    messages = []
    for native in (None, False):
        robot = vsa_pin.VSARobot(pendulum(20.0).spec, native=native)
        ctrl = C.LinkSideController(robot, 1.0, 0.1, [0.0], tol=1e-300, rtol=0.0)
        s = vsa_pin.State(0.0, np.zeros(1), np.zeros(1), np.array([0.3]), np.zeros(1))
        with pytest.raises(vsa_pin.ConvergenceError, match=r"q̄ \(newton\) did not converge in 50 iterations") as e:
            ctrl.compute(s)
        messages.append(str(e.value).split(":")[0])
    assert messages[0] == messages[1]


@pytest.mark.parametrize("integrator", ["adaptive", "fixed"])
def test_plant_step_native_equals_python(integrator: str) -> None:
    """Plant.step: the kernel's RK4 sub-steps equal Python's (state, sub-step and rejection counts)."""
    robot, pure = _pair("panda_mixed")
    plants = [vsa_pin.Plant(r, 1e-3, integrator, on_deflection="ignore") for r in (robot, pure)]
    for p in plants:
        p.reset(Q0, dq=np.full(7, 0.5))
    tau = pure.gravity(Q0)
    for i in range(50):
        ext = np.full(7, 2.0) if 10 <= i < 20 else None
        for p in plants:
            p.step(tau + (i % 3), ext)
    a, b = plants
    assert np.allclose(a.x, b.x, rtol=0, atol=1e-11)
    assert (a.substeps, a.rejected) == (b.substeps, b.rejected)


def _closed_loop(robot: vsa_pin.VSARobot, integrator: str, feedback: bool, **kw) -> vsa_pin.SimLog:  # type: ignore[no-untyped-def]
    plant = vsa_pin.Plant(robot, 1 / 3330, integrator, on_deflection=kw.pop("on_deflection", "ignore"))
    plant.reset(kw.pop("q0", Q0))
    ctrl: object = C.LinkSideController(robot, 50.0, 3.0, Q0)
    if feedback:
        ctrl = C.TorqueFeedback(ctrl, 0.5 * np.asarray(robot.motor_inertia))  # type: ignore[arg-type]
    events = kw.pop(
        "events",
        [
            vsa_pin.Impulse(0.0301, 0.0702, np.full(7, 4.0)),  # edges inside control periods
            vsa_pin.Impulse(0.09, 0.12, np.array([0.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0])),
            vsa_pin.GainChange(0.1, kp=10.0),
            vsa_pin.TargetChange(0.13, Q0 + 0.05),
        ],
    )
    return vsa_pin.simulate(plant, ctrl, kw.pop("duration", 0.2), events=events, progress=False, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("integrator", ["adaptive", "fixed"])
@pytest.mark.parametrize("feedback", [False, True])
def test_simulate_compiled_loop_equals_python(integrator: str, feedback: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """simulate with (66) (± the torque loop (56)), impulses, gain and target changes: the compiled loop logs what Python logs."""
    robot, pure = _pair("panda")
    runs = []
    from vsa_pin.backends.compiled import CompiledBackend

    compiled = CompiledBackend.run_loop
    monkeypatch.setattr(CompiledBackend, "run_loop", lambda self, *a, **k: runs.append(a[2]) or compiled(self, *a, **k))
    a = _closed_loop(robot, integrator, feedback)
    assert sum(runs) > 0.9 * 0.2 * 3330  # most cycles ran in the compiled loop
    b = _closed_loop(pure, integrator, feedback)
    for f in ("q", "dq", "theta", "dtheta", "u", "tau_m", "tau", "qbar", "q_des", "kp", "tau_ext"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-8), f
    for f in ("H", "V", "V1"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-9), f


def test_compiled_loop_with_model_error_and_sensors_equals_python(monkeypatch: pytest.MonkeyPatch) -> None:
    """A nominal controller on a heavier plant, reading noisy delayed sensors through (56): the compiled loop logs what Python logs."""
    runs = []
    from vsa_pin.backends.compiled import CompiledBackend

    compiled = CompiledBackend.run_loop
    monkeypatch.setattr(CompiledBackend, "run_loop", lambda self, *a, **k: runs.append(a[2]) or compiled(self, *a, **k))
    sens = vsa_pin.Sensors(noise={"q": 1e-4, "theta": 1e-4, "dtheta": 1e-3, "tau": 0.05}, bias={"tau": 0.2}, delay=1, seed=5)
    logs = []
    for native in (True, False):
        nominal = vsa_pin.load_robot(ROBOTS / "panda.yaml", native=native)
        truth = nominal.perturbed(mass_scale=1.2, payload=vsa_pin.Payload("panda_link7", 1.0))
        plant = vsa_pin.Plant(truth, 1 / 3330, on_deflection="ignore")
        plant.reset(Q0)
        ctrl = C.TorqueFeedback(C.LinkSideController(nominal, 50.0, 3.0, Q0), 0.5 * np.asarray(nominal.motor_inertia))
        events = [vsa_pin.Impulse(0.0301, 0.0702, np.full(7, 4.0))]
        logs.append(vsa_pin.simulate(plant, ctrl, 0.2, events=events, sensors=sens, progress=False))
    assert sum(runs) > 0.9 * 0.2 * 3330  # most cycles ran in the compiled loop
    a, b = logs
    for f in ("q", "theta", "u", "tau_m", "qbar", "q_meas", "dtheta_meas", "tau_meas"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-8), f


def test_simulate_sigma_change_reaches_the_kernel() -> None:
    """A SigmaChange mid-run changes the kernel's springs: the VSA arm's run matches pure Python."""
    logs = []
    for native in (None, False):
        robot = vsa_pin.load_robot(ROBOTS / "vsa_arm2.yaml", native=native)
        q0 = np.array([2.8, -0.3])
        plant = vsa_pin.Plant(robot, 1 / 3330)
        plant.reset(q0)
        ctrl = C.LinkSideController(robot, 20.0, 1.0, q0 + 0.1)
        logs.append(vsa_pin.simulate(plant, ctrl, 0.3, events=[vsa_pin.SigmaChange(0.1, [0.05, 0.15])], progress=False))
    assert not np.allclose(logs[0].sigma[0], logs[0].sigma[-1])
    assert np.allclose(logs[0].q, logs[1].q, rtol=0, atol=1e-9)


def test_compiled_loop_reports_deflection_events_as_python_does() -> None:
    """A push past max_deflection: the same events (time, joint) from the compiled loop as from Python, and raise stops both at one cycle."""
    robot, pure = _pair("panda")
    push = [vsa_pin.Impulse(0.02, 0.12, np.full(7, 60.0))]
    out = []
    for r in (robot, pure):
        plant_events = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeflectionLimitWarning)
            log = _closed_loop(r, "adaptive", False, on_deflection="warn", events=push)
        plant_events = log.meta["plant_events"]
        out.append((plant_events, log))
    assert out[0][0] and out[0][0] == out[1][0]
    stopped = [_closed_loop(r, "adaptive", False, on_deflection="raise", events=push) for r in (robot, pure)]
    assert stopped[0].meta["stopped"] and stopped[0].meta["stopped"] == stopped[1].meta["stopped"]
    assert len(stopped[0].t) == len(stopped[1].t) < 0.2 * 3330
    assert np.allclose(stopped[0].q, stopped[1].q, atol=1e-8)


def test_compiled_loop_qbar_failure_raises_as_python_does() -> None:
    """A push that breaks the q̄ solve inside the compiled loop raises the same ConvergenceError at the same time as Python."""
    out = []
    for native in (None, False):
        robot = vsa_pin.VSARobot(pendulum(20.0).spec, native=native)
        plant = vsa_pin.Plant(robot, 1 / 3330, "fixed", on_deflection="ignore")
        plant.reset([0.0])
        ctrl = C.LinkSideController(robot, 1.0, 0.0, [0.0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            with pytest.raises(vsa_pin.ConvergenceError, match=r"q̄ \(newton\) did not converge") as e:
                vsa_pin.simulate(plant, ctrl, 0.2, events=[vsa_pin.Impulse(0.05, 0.2, [1e100])], progress=False)
        out.append((str(e.value).split(":")[0], plant.t))
    assert out[0] == out[1]


def test_compiled_loop_leaves_a_non_finite_step_undone() -> None:
    """run_loop stops before a step that ends non-finite (NON_FINITE), keeps the state, and Plant.step then raises."""
    robot = pendulum(20.0)
    plant = vsa_pin.Plant(robot, 1 / 3330, "fixed", on_deflection="ignore")
    plant.reset([0.0])
    ctrl = C.LinkSideController(robot, 1.0, 0.0, [0.0])
    law = robot.engine.make_law(ctrl.loop_law())
    logs = tuple(np.zeros((5, w)) for w in (4, 1, 1, 1))
    x0 = plant.x.copy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        done, status = robot.engine.run_loop(plant, law, 4, 0.0, np.array([1e300]), None, logs, 0)
        assert (done, status) == (1, LoopStatus.NON_FINITE)
        assert np.array_equal(plant.x, x0) and np.array_equal(logs[0][0], x0)
        with pytest.raises(vsa_pin.NonFiniteStateError, match="the plant state stopped being finite after t = 0 s"):
            plant.step(logs[2][0], np.array([1e300]))
    assert np.array_equal(plant.x, x0)


def test_native_flag() -> None:
    """native=False gives pure Python; sigma set on the robot reaches the kernel's springs."""
    robot, pure = _pair("vsa_arm2")
    assert pure.backend == "python" and pure.kernel is None
    robot.sigma = [0.1, 0.1]
    phi = np.array([0.05, -0.02])
    assert np.allclose(robot.kernel.springs(phi)[0], robot.spring_torque(phi), atol=1e-13)
    assert not np.allclose(robot.kernel.springs(phi)[0], pure.spring_torque(phi))


def test_native_required_but_spring_unknown(monkeypatch: pytest.MonkeyPatch) -> None:
    """A spring type the kernel lacks: the default falls back to Python and says why; native=True raises naming the types it knows."""
    from vsa_pin.springs import linear

    monkeypatch.setattr(linear._LinearGroup, "kernel_parameters", lambda self: None)
    robot = pendulum(20.0)
    assert robot.backend == "python"
    assert robot.native_reason == "a spring type it does not evaluate; it knows: antagonistic, linear, passive, progressive, table"
    with pytest.raises(NativeUnavailable, match="the compiled kernel is not available: a spring type it does not evaluate"):
        vsa_pin.VSARobot(robot.spec, native=True)


class _OwnMotorPD(C.Controller):
    """A user's own motor PD about the motor pose holding q_d, with gravity at q_d (not a shipped class)."""

    def _target_changed(self) -> None:
        self.g_des = self.robot.gravity(self.q_des)
        self.theta_des = self.robot.motor_position_for(self.q_des)

    def compute(self, state):  # type: ignore[no-untyped-def]
        return self.g_des - self.kp @ (state.theta - self.theta_des) - self.kd @ state.dtheta


def _cartesian(robot: vsa_pin.VSARobot) -> C.CartesianImpedanceController:
    """The Cartesian impedance holding the Panda's hand where it is at Q0 (turned 0.2 rad), with null-space and posture springs."""
    probe = C.CartesianImpedanceController(robot, "panda_hand_tcp", (800.0, 50.0), 10.0, np.eye(4))
    x = probe.pose(Q0) * pin.SE3(pin.exp3(np.array([0.0, 0.2, 0.0])), np.zeros(3))
    return C.CartesianImpedanceController(robot, "panda_hand_tcp", (800.0, 50.0), 10.0, x, 5.0, Q0, posture_stiffness=2.0)


_LAWS = {
    "motor_pd": lambda r: C.MotorPDController(r, 400.0, 5.0, Q0),
    "motor_pd_feedback": lambda r: C.TorqueFeedback(C.MotorPDController(r, 400.0, 5.0, Q0), 0.5 * np.asarray(r.motor_inertia)),
    "link_pd": lambda r: C.LinkPDController(r, 40.0, 3.0, Q0),
    "link_pd_feedback": lambda r: C.TorqueFeedback(C.LinkPDController(r, 40.0, 3.0, Q0), 0.5 * np.asarray(r.motor_inertia)),
    "own": lambda r: _OwnMotorPD(r, 400.0, 5.0, Q0),
    "link_damping": lambda r: C.LinkSideDamping(C.LinkSideController(r, 50.0, 3.0, Q0), 3.0),
    "link_damping_motor_pd": lambda r: C.LinkSideDamping(C.MotorPDController(r, 400.0, 5.0, Q0), 3.0, 0.5 * np.asarray(r.motor_inertia)),
    "cartesian": lambda r: _cartesian(r),
    "own_feedback": lambda r: C.TorqueFeedback(_OwnMotorPD(r, 400.0, 5.0, Q0), 0.5 * np.asarray(r.motor_inertia)),
}


@pytest.mark.parametrize("name", sorted(_LAWS))
def test_every_controller_runs_in_the_compiled_loop_as_in_python(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """(65), (67), a user's own controller, each ± the torque loop (56), with pushes and gain and target changes: the
    compiled loop runs most cycles and logs what Python logs."""
    from vsa_pin.backends.compiled import CompiledBackend

    runs = []
    compiled = CompiledBackend.run_loop
    monkeypatch.setattr(CompiledBackend, "run_loop", lambda self, *a, **k: runs.append(a[2]) or compiled(self, *a, **k))
    logs = []
    events = [
        vsa_pin.Impulse(0.0301, 0.0702, np.full(7, 4.0)),
        vsa_pin.GainChange(0.1, kd=4.0),
        vsa_pin.TargetChange(0.13, Q0 + 0.05),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", C.GainBelowBoundWarning)
        for robot in _pair("panda"):
            plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore")
            plant.reset(Q0)
            logs.append(vsa_pin.simulate(plant, _LAWS[name](robot), 0.2, events=events, progress=False))
    assert sum(runs) > 0.9 * 0.2 * 3330  # most cycles ran in the compiled loop
    a, b = logs
    for f in ("q", "dq", "theta", "dtheta", "u", "tau_m", "qbar", "q_des", "kd"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-8), f
    assert np.all(np.isfinite(a.qbar))  # q̄ of the logged samples, though these controllers do not compute it


@pytest.mark.parametrize("kind", ["motor_pd", "link_pd", "own"])
def test_compiled_loop_follows_a_reference_with_sensors_and_model_error_as_python(kind: str) -> None:
    """Along a reference q_d(t), on a heavier plant read through noisy delayed sensors: the compiled loop logs what Python logs."""
    sens = vsa_pin.Sensors(noise={"q": 1e-4, "theta": 1e-4, "dtheta": 1e-3}, delay=1, seed=3)
    ref = vsa_pin.Trajectory([0.0, 0.2], [Q0, Q0 + 0.1])
    logs = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", C.GainBelowBoundWarning)
        for native in (True, False):
            nominal = vsa_pin.load_robot(ROBOTS / "panda.yaml", native=native)
            truth = nominal.perturbed(mass_scale=1.2)
            plant = vsa_pin.Plant(truth, 1 / 3330, on_deflection="ignore")
            plant.reset(Q0)
            ctrl = _LAWS[kind](nominal)
            ctrl.set_target(ref)
            logs.append(vsa_pin.simulate(plant, ctrl, 0.2, sensors=sens, progress=False))
    a, b = logs
    for f in ("q", "theta", "u", "q_des", "qbar", "theta_meas"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-8), f
    assert not np.allclose(a.q_des[0], a.q_des[-1])


def test_an_own_controller_raising_in_the_compiled_loop_raises_as_in_python() -> None:
    """A user's compute that raises at t = 0.1 s: the same error from the compiled loop as from Python, the plant at the same time."""

    class Failing(_OwnMotorPD):
        def compute(self, state):  # type: ignore[no-untyped-def]
            if state.t >= 0.1:
                raise ValueError(f"no command at t = {state.t:.4f} s")
            return super().compute(state)

    out = []
    for robot in _pair("panda"):
        plant = vsa_pin.Plant(robot, 1 / 3330)
        plant.reset(Q0)
        with pytest.raises(ValueError, match=re.escape("no command at t = 0.1003 s")):
            vsa_pin.simulate(plant, Failing(robot, 400.0, 5.0, Q0), 0.2, progress=False)
        out.append((plant.t, plant.x.copy()))
    assert out[0][0] == out[1][0] and np.allclose(out[0][1], out[1][1], atol=1e-9)


# ---------------------------------------------------------------------------------------------------- m > n motors
def _via_robots() -> dict[str, Any]:
    from .test_via_model import KINDS

    return KINDS


@pytest.mark.parametrize("kind", ["stiffness_motor", "pair_exponential", "pair_tension", "mixed"])
def test_kernel_elastic_terms_match_the_elastic_model(kind: str, rng: np.random.Generator) -> None:
    """The kernel's −∂U/∂q, ∂U/∂θ, ∂²U/∂q², ∂²U/∂q∂θ and the two-motor joints' U equal ElasticModel's to 1e-12 at random points."""
    robot = _via_robots()[kind]()
    assert robot.backend == "native" and robot.kernel.nm == robot.nm
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, robot.nq)
        theta = robot.motors_for(q, rng.uniform(0.05, 0.35, robot.nm - robot.nq)) + rng.uniform(-0.3, 0.3, robot.nm)
        link, motor, k, coupling, potential = robot.kernel.elastic(theta, q)
        refs = (robot.elastic_link_torque(theta, q), robot.elastic_motor_torque(theta, q), robot.joint_stiffness(theta, q),
                robot.elastic_coupling(theta, q))
        for got, ref in zip((link, motor, k, coupling), refs):
            assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * (1.0 + np.abs(ref).max()))
        assert potential == pytest.approx(robot.elastic_potential(theta, q), rel=1e-12, abs=1e-12)  # every joint has two motors


def _counting(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The cycles each call of the compiled loop runs (CompiledBackend.run_loop, counted)."""
    from vsa_pin.backends.compiled import CompiledBackend

    runs: list[int] = []
    compiled = CompiledBackend.run_loop
    monkeypatch.setattr(CompiledBackend, "run_loop", lambda self, *a, **k: runs.append(a[2]) or compiled(self, *a, **k))
    return runs


VIA_FIELDS = ("q", "dq", "theta", "dtheta", "u", "tau_m", "qbar", "q_des", "sigma", "H", "V", "theta_meas", "tau_meas")


def _via_robot(spec: str, native: bool) -> vsa_pin.VSARobot:
    """robots/qbmove_arm2.yaml (exponential pairs), or the 2-DoF arm with a stiffness motor on each joint and 4 N m drives
    on a torque-speed line to 2 rad/s."""
    if spec == "qbmove_arm2":
        return vsa_pin.load_robot(ROBOTS / "qbmove_arm2.yaml", native=native)
    from .test_via_model import arm, stiffness_motor

    return vsa_pin.VSARobot(arm(stiffness_motor(), stiffness_motor(), max_motor_torque=4.0, max_motor_speed=2.0).spec, native=native)


def _via_log(robot: vsa_pin.VSARobot, controller: Any, over: float, sensors: Any = None, events: Any = (),
             duration: float = 0.3) -> vsa_pin.SimLog:
    """A run from rest at q = (0.3, 0.2) with the initial σ, the first stiffness motor started ``over`` [rad] past it."""
    plant = vsa_pin.Plant(robot, 1e-3, on_deflection="ignore")
    q0 = np.array([0.3, 0.2])
    theta = np.array(robot.motors_for(q0), dtype=float)
    if over:
        theta[robot.motor_names.index(f"{robot.joint_names[0]}_sigma")] += over
    plant.reset(q0, theta=theta)
    return vsa_pin.simulate(plant, controller, duration, 1000.0, events=list(events), sensors=sensors, progress=False)


@pytest.mark.parametrize("spec", ["qbmove_arm2", "stiffness_motor"])
def test_generalised_66_compiled_loop_equals_python(spec: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """The generalised (66) with a push, a stiffness target change, a range stop reached, saturating drives and delayed
    noisy sensors: the compiled loop runs most cycles and logs what Python logs (1e-8)."""
    runs = _counting(monkeypatch)
    sens = vsa_pin.Sensors(noise={"q": 1e-4, "theta": 1e-4, "dtheta": 1e-3, "tau": 0.01}, delay=1, seed=4)
    over = 0.05 if spec == "stiffness_motor" else 0.0  # the σ motor starts past its range [0, 0.4]: its stop pushes back
    logs = []
    for native in (True, False):
        robot = _via_robot(spec, native)
        assert robot.backend == ("native" if native else "python")
        joint = robot.joint_names[int(robot.stiffness_joints[0])]
        events = [vsa_pin.Impulse(0.05, 0.08, np.array([1.5, -1.0])), vsa_pin.SigmaChange(0.15, {joint: 0.3})]
        ctrl = C.LinkSideController(robot, 30.0, 0.3, [0.4, 0.1], sigma_des=0.2, ks=2.0)
        logs.append(_via_log(robot, ctrl, over, sens, events))
    assert sum(runs) > 0.9 * 300  # most cycles ran in the compiled loop
    a, b = logs
    for f in VIA_FIELDS:
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-8), f
    assert np.all(np.isfinite(a.V)) and not np.allclose(a.sigma[-1], a.sigma[0])
    if spec == "stiffness_motor":
        assert a.meta["saturated_cycles"] > 0  # the drives saturated
        assert np.max(a.theta[:, 1]) > 0.4  # the σ motor was past its range: the stop acted
        assert np.max(np.abs(a.dtheta)) > 1.0  # fast enough that the torque-speed line cut the drives' torque


class _OwnMotorHold(C.Controller):
    """A user's own law on m motors: a motor PD about the motor pose holding q_d at the initial σ."""

    def _target_changed(self) -> None:
        self.theta_des = np.asarray(self.robot.motors_for(self.q_des), dtype=float)
        self.g_des = np.asarray(self.robot.elastic_motor_torque(self.theta_des, self.q_des), dtype=float)

    def compute(self, state):  # type: ignore[no-untyped-def]
        return self.g_des - 200.0 * (state.theta - self.theta_des) - self.kd @ state.dtheta


@pytest.mark.parametrize("kind", ["motor_pd", "motor_pd_reference", "link_side_reference", "own", "own_feedback"])
def test_controllers_on_m_motors_run_in_the_compiled_loop_as_in_python(kind: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """(65) generalised (± a stiffness reference s_d(t)), (66) along s_d(t), a user's own m-motor law (± (56)), with a
    push and a model error: the compiled loop runs most cycles and logs what Python logs (1e-8)."""
    runs = _counting(monkeypatch)

    def sweep(t: float) -> list[float]:
        return [0.15 + 0.5 * t, 0.25 - 0.3 * t]

    laws = {
        "motor_pd": lambda r: C.MotorPDController(r, 150.0, 1.0, [0.4, 0.1], sigma_des=0.2, ks=20.0),
        "motor_pd_reference": lambda r: C.MotorPDController(r, 150.0, 1.0, [0.4, 0.1], sigma_des=sweep, ks=20.0),
        "link_side_reference": lambda r: C.LinkSideController(r, 30.0, 0.3, [0.4, 0.1], sigma_des=sweep, ks=2.0),
        "own": lambda r: _OwnMotorHold(r, 0.0, 1.0, [0.4, 0.1]),
        "own_feedback": lambda r: C.TorqueFeedback(_OwnMotorHold(r, 0.0, 1.0, [0.4, 0.1]), 0.5 * np.asarray(r.motor_inertia)),
    }
    logs = []
    for native in (True, False):
        nominal = _via_robot("stiffness_motor", native)
        truth = nominal.perturbed(mass_scale=1.1)
        logs.append(_via_log(truth, laws[kind](nominal), 0.0, events=[vsa_pin.Impulse(0.05, 0.08, np.array([1.5, -1.0]))],
                             duration=0.2))
    assert sum(runs) > 0.9 * 200
    a, b = logs
    for f in ("q", "dq", "theta", "dtheta", "u", "tau_m", "qbar", "q_des", "sigma", "H"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-8), f
    assert np.all(np.isfinite(a.qbar))
    if kind == "link_side_reference":  # V at the logged s_d(t) of each cycle
        assert np.all(np.isfinite(a.V)) and np.allclose(a.V, b.V, rtol=0, atol=1e-8)
    if kind.endswith("reference"):
        assert not np.allclose(a.sigma[-1], a.sigma[0], atol=0.02)  # the stiffness followed s_d(t)


def test_compiled_loop_reports_deflection_events_on_m_motors_as_python_does() -> None:
    """A push on a 2-DoF arm with exponential pairs (max_deflection 0.05 rad) under the generalised (66): the compiled loop
    records the same deflection events (the pair's mean past max_deflection) as Python, and stops where Python does on "raise"."""
    from .test_via_model import arm, pair

    spec = arm(pair(), pair(), max_deflection=0.05).spec
    push = [vsa_pin.Impulse(0.02, 0.06, np.array([8.0, 4.0]))]
    out = []
    for native in (True, False):
        robot = vsa_pin.VSARobot(spec, native=native)
        for mode in ("record", "raise"):
            plant = vsa_pin.Plant(robot, 1e-3, on_deflection=mode)
            plant.reset([0.3, 0.2])
            ctrl = C.LinkSideController(robot, 30.0, 0.3, [0.3, 0.2], sigma_des=0.1, ks=2.0)
            out.append(vsa_pin.simulate(plant, ctrl, 0.15, 1000.0, events=push, progress=False))
    recorded, stopped, recorded_py, stopped_py = out
    assert recorded.meta["plant_events"] and recorded.meta["plant_events"] == recorded_py.meta["plant_events"]
    assert stopped.meta["stopped"] and stopped.meta["stopped"] == stopped_py.meta["stopped"]
    assert len(stopped.t) == len(stopped_py.t) < len(recorded.t)
    assert np.allclose(recorded.q, recorded_py.q, rtol=0, atol=1e-8)


def test_a_sigma_set_on_an_ordinary_joint_of_a_robot_with_stiffness_motors_reaches_the_kernel(rng: np.random.Generator) -> None:
    """On an arm with a tension pair on one joint and an ordinary antagonistic spring on the other, robot.sigma on the
    ordinary joint reloads the kernel's springs (the pair keeps its own) and the elastic terms still equal ElasticModel's."""
    from .test_via_model import TENSION, arm, pair

    robot = vsa_pin.VSARobot(arm({}, pair(TENSION)).spec, native=True)
    robot.sigma = {"shoulder": 0.2}
    q = rng.uniform(-0.5, 0.5, 2)
    theta = robot.motors_for(q) + rng.uniform(-0.05, 0.05, robot.nm)
    link, motor, k, _, _ = robot.kernel.elastic(theta, q)
    assert np.allclose(link, robot.elastic_link_torque(theta, q), rtol=1e-12, atol=1e-12)
    assert np.allclose(motor, robot.elastic_motor_torque(theta, q), rtol=1e-12, atol=1e-12)
    assert np.allclose(k, robot.joint_stiffness(theta, q), rtol=1e-12, atol=1e-12)


def test_an_impact_with_stiffness_motors_in_the_compiled_loop_logs_what_python_logs(monkeypatch: pytest.MonkeyPatch) -> None:
    """examples/via_safety.py's arm (stiffness motors) swung into its padded wall under the generalised (66) for 0.12 s
    (the contact at 75 ms): both backends log the same motion, commands and contact forces (1e-8)."""
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    import via_safety

    logs = []
    for native in (True, False):
        robot = vsa_pin.VSARobot(via_safety.build().spec, native=native)
        robot.environment.add(via_safety.WALL)
        logs.append(via_safety.swing(robot, via_safety.STIFF, 0.12))
    a, b = logs
    assert a.meta["backend"] == "native" and b.meta["backend"] == "python"
    assert np.max(np.linalg.norm(a.contact_force, axis=-1)) > 10.0  # the hand hit the pad
    for f in ("q", "dq", "theta", "u", "qbar", "contact_force", "H"):
        assert np.allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-8), f
