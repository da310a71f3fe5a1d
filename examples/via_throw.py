"""Explosive motion: a throw where a stiffness profile (soft wind-up, then stiff) beats the best constant stiffness.

A one-link arm (the pendulum of robots/pendulum.urdf, 1 kg at 0.5 m, turning in a horizontal plane:
gravity along its axis) is driven through an FSJ-like stiffness motor's antagonistic mechanism
ψ = 2k cosh(aσ) sinh(aφ) (k = 4 N m, a = 3 /rad: 24 N m/rad at rest with σ = 0, 75 N m/rad with
σ = 0.6 rad). Its position motor (B = 0.05 kg m²) has a DC drive's torque–speed line: 20 N m at
stall, nothing toward the motion at v_max = 4 rad/s (`max_motor_speed`). A rigid arm could not
move the link faster than v_max; a spring can, by storing energy and giving it back.

The input class, the same for both arms: the position motor's drive is commanded full backward
until a switch time t₁ (the wind-up), then full forward (the drive saturates on its torque–speed
line), and the stiffness motor follows a stiffness target s_d(t) (a PD with the mechanism's
reaction fed forward). The score is the peak link speed |q̇| within the first 0.6 s, from rest.

* constant stiffness: s_d = σ held, for each σ of a grid over the stiffness motor's range;
  t₁ optimised for each;
* a stiffness profile: s_d soft (σ = 0, the range's low end) until t₁ + Δ, then stiff (σ = 0.6 rad,
  its high end); t₁ and the delay Δ optimised.

Each optimisation is scipy.optimize.minimize (Nelder–Mead, bounded) started from the best of a
seeded Latin-hypercube sample of the parameters. The run prints, per σ, the best peak and its t₁;
then the profile's best peak, its ratio to the best constant one, the work each motor did up to
the peak, and the bound the drive's line sets on the constant arm: the drive's power τ θ̇ is at most
τ_max v_max / 4 (at θ̇ = v_max / 2), so ½ I q̇² ≤ τ_max v_max t / 4 at the peak's time t
(no damping; the springs and the motors hold the rest of the work).

The stiffness motor (B_σ = 0.02 kg m², 100 N m, 30 rad/s) adds work of its own when it stiffens
the loaded spring: that is how a variable stiffness actuator puts more energy into a throw, and
the run prints how much.

Writes via_throw.png (next to this script unless --out is given). About 8 s on the compiled kernel
(90 s in pure Python; `--quick`: about a second).

Run:  python examples/via_throw.py [--quick] [--out docs/]
"""

from __future__ import annotations

import argparse
import warnings
from dataclasses import dataclass
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

import vsa_pin
from vsa_pin import controllers

ROOT = Path(__file__).resolve().parents[1]
TAU_MAX, V_MAX = 20.0, 4.0  # [N m] the position drive's stall torque, [rad/s] its zero-torque speed
SOFT, STIFF = 0.0, 0.6  # [rad] the stiffness motor's range
SPEC = {
    "urdf": "pendulum.urdf",
    "name": "throw-arm",
    "gravity": [0.0, -9.81, 0.0],  # along the joint's axis: the link turns in a horizontal plane
    "joints": {"hinge": {
        "motor_inertia": 0.05, "max_motor_torque": TAU_MAX, "max_motor_speed": V_MAX, "max_deflection": 1.5, "sigma": SOFT,
        "spring": {"type": "antagonistic", "torque_scale": 4.0, "rate": 3.0},
        "stiffness_motor": {"motor_inertia": 0.02, "max_motor_torque": 100.0, "max_motor_speed": 30.0, "range": [SOFT, STIFF]},
    }},
}
RATE = 500.0  # [Hz] the control rate (the plant steps at it: RK4, exact to 1e-6 rad/s of the peak against 4 sub-steps)
WINDOW = 0.6  # [s] the throw: the peak link speed is taken within it
COMMAND = 10.0 * TAU_MAX  # [N m] "full": above what the drive can give, which saturates it on its line
KS, B_SIGMA = 800.0, 0.02  # K_S [N m/rad] of the stiffness motor's PD; its inertia [kg m²] (the spec's)
WIND_UP = (0.0, 0.3)  # [s] the bounds of t₁
DELAY = (0.0, 0.3)  # [s] the bounds of Δ
SEED = 0


@dataclass(frozen=True)
class Setting:
    """How hard the optimisers try: the σ grid, and per optimisation the seeded samples and Nelder–Mead's evaluations."""

    grid: int
    samples: int
    evaluations: int


FULL = Setting(grid=7, samples=8, evaluations=24)
QUICK = Setting(grid=3, samples=2, evaluations=3)


class ThrowInput(controllers.Controller):
    """The throw's input: the position motor full backward until t₁ [s], then full forward; the stiffness motor on a
    PD to s_d(t) [rad] with the mechanism's reaction ∂U/∂σ fed forward, u_σ = ∂U/∂σ + K_S (s_d − σ) − 2√(K_S B_σ) σ̇."""

    reads = ("q", "theta", "dtheta")

    def __init__(self, robot: vsa_pin.VSARobot, wind_up: float, sigma: float, stiffen: float | None) -> None:
        super().__init__(robot, 0.0, 0.0, np.zeros(robot.nq))
        self.wind_up, self.sigma, self.stiffen = wind_up, sigma, stiffen

    def target(self, t: float) -> float:
        """s_d [rad] at time t [s]: σ held (no ``stiffen``), or soft until ``stiffen`` [s] and stiff after."""
        if self.stiffen is None:
            return self.sigma
        return SOFT if t < self.stiffen else STIFF

    def compute(self, state: controllers.Measurements) -> np.ndarray:
        reaction = self.robot.elastic_motor_torque(state.theta, state.q)[1]
        u_sigma = reaction + KS * (self.target(state.t) - state.theta[1]) - 2.0 * np.sqrt(KS * B_SIGMA) * state.dtheta[1]
        return np.array([-COMMAND if state.t < self.wind_up else COMMAND, u_sigma])


def build() -> vsa_pin.VSARobot:
    """The one-link arm with its stiffness motor."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", vsa_pin.PurePythonWarning)
        return vsa_pin.VSARobot.from_dict(SPEC, base_dir=ROOT / "robots")


def throw(robot: vsa_pin.VSARobot, wind_up: float, sigma: float | None = None, delay: float | None = None) -> vsa_pin.SimLog:
    """One throw from rest: at constant ``sigma`` [rad], or (``delay`` [s]) stiffening at t₁ + Δ."""
    start = SOFT if sigma is None else sigma
    ctrl = ThrowInput(robot, wind_up, start, None if delay is None else wind_up + delay)
    plant = vsa_pin.Plant(robot, 1.0 / RATE, "fixed", substeps=1, on_deflection="ignore")
    plant.reset([0.0], theta=robot.motors_for(np.zeros(1), np.array([start])))
    return vsa_pin.simulate(plant, ctrl, WINDOW, RATE, progress=False, log_rate=None, log_qbar=False)


def peak(log: vsa_pin.SimLog) -> tuple[float, int]:
    """The peak link speed |q̇| [rad/s] of a throw, and its sample."""
    k = int(np.argmax(np.abs(log.dq[:, 0])))
    return float(abs(log.dq[k, 0])), k


def work(log: vsa_pin.SimLog, upto: int) -> np.ndarray:
    """Each motor's work [J] up to sample ``upto``: Σ τ_m Δθ over the cycles (the torque is held over each)."""
    return np.sum(log.tau_m[:upto] * np.diff(log.theta[: upto + 1], axis=0), axis=0)


def optimise(run, bounds: list[tuple[float, float]], setting: Setting) -> tuple[vsa_pin.SimLog, np.ndarray]:  # type: ignore[no-untyped-def]
    """The throw ``run(x)`` with the largest peak found, and its x: the best of a seeded Latin-hypercube sample of x within
    ``bounds``, refined by bounded Nelder–Mead (at most ``setting.evaluations`` more throws)."""
    lo, hi = np.array(bounds).T
    tried: dict[tuple[float, ...], vsa_pin.SimLog] = {}

    def score(x: np.ndarray) -> float:
        key = tuple(float(v) for v in np.clip(x, lo, hi))
        if key not in tried:
            tried[key] = run(np.array(key))
        return -peak(tried[key])[0]

    sample = qmc.scale(qmc.LatinHypercube(d=len(bounds), seed=SEED).random(setting.samples), lo, hi)
    x0 = min(sample, key=score)
    simplex = np.vstack([x0, x0 + np.diag(np.where(x0 + 0.1 * (hi - lo) <= hi, 0.1, -0.1) * (hi - lo))])
    minimize(score, x0, method="Nelder-Mead", bounds=bounds, options={"maxfev": setting.evaluations, "initial_simplex": simplex})
    best = min(tried, key=lambda key: -peak(tried[key])[0])
    return tried[best], np.array(best)


@dataclass(frozen=True)
class Result:
    """What :func:`compare` found: per σ of the grid (σ [rad], peak [rad/s], t₁ [s]); the best constant throw and the
    best profile throw, with their parameters."""

    grid: list[tuple[float, float, float]]
    constant: vsa_pin.SimLog
    constant_sigma: float
    constant_wind_up: float
    profile: vsa_pin.SimLog
    profile_wind_up: float
    profile_delay: float

    @property
    def ratio(self) -> float:
        """The profile's peak link speed over the best constant one's."""
        return peak(self.profile)[0] / peak(self.constant)[0]


def compare(robot: vsa_pin.VSARobot, setting: Setting = FULL) -> Result:
    """The best constant-σ throw over the grid, and the best soft → stiff throw, each with t₁ (and Δ) optimised."""
    grid, logs = [], []
    for sigma in np.linspace(SOFT, STIFF, setting.grid):
        log, x = optimise(lambda x, s=float(sigma): throw(robot, float(x[0]), sigma=s), [WIND_UP], setting)
        grid.append((float(sigma), peak(log)[0], float(x[0])))
        logs.append(log)
    best = int(np.argmax([row[1] for row in grid]))
    profile, x = optimise(lambda x: throw(robot, float(x[0]), delay=float(x[1])), [WIND_UP, DELAY],
                          Setting(setting.grid, 2 * setting.samples, 2 * setting.evaluations))
    return Result(grid, logs[best], grid[best][0], grid[best][2], profile, float(x[0]), float(x[1]))


def drive_bound(robot: vsa_pin.VSARobot, t: float) -> float:
    """The largest link speed [rad/s] the position drive's line allows by time t [s] from rest, with no other source
    of work: ½ I q̇² ≤ τ_max v_max t / 4 (the drive's power τ θ̇ ≤ τ_max θ̇ (1 − θ̇/v_max) ≤ τ_max v_max / 4)."""
    inertia = float(robot.mass_matrix(np.zeros(1))[0, 0])
    return float(np.sqrt(TAU_MAX * V_MAX * t / (2.0 * inertia)))


def options(ap: argparse.ArgumentParser) -> None:
    """This script's own option: --quick."""
    ap.add_argument("--quick", action="store_true", help="a coarse grid and few optimiser evaluations (about a second)")


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, None, argv, outputs=["via_throw.png"], options=options)
    robot = build()
    setting = QUICK if args.quick else FULL
    print(f"{robot.spec.name}: position drive {TAU_MAX:g} N m at stall, v_max = {V_MAX:g} rad/s; stiffness "
          f"{', '.join(f'{k:.0f}' for k in (robot.joint_stiffness(robot.motors_for(np.zeros(1), np.array([s])), np.zeros(1))[0] for s in (SOFT, STIFF)))} "
          f"N m/rad at rest with sigma {SOFT:g} and {STIFF:g} rad; the peak link speed within {WINDOW:g} s from rest")
    result = compare(robot, setting)
    for sigma, best, wind_up in result.grid:
        print(f"  constant sigma {sigma:.2f} rad: peak {best:.3f} rad/s (wind-up t1 = {wind_up * 1e3:.0f} ms)")
    (v_const, k_const), (v_prof, k_prof) = peak(result.constant), peak(result.profile)
    t_const = float(result.constant.t[k_const] - result.constant.t[0])
    print(f"best constant: sigma {result.constant_sigma:.2f} rad, peak {v_const:.3f} rad/s = {v_const / V_MAX:.2f} v_max at "
          f"t = {t_const * 1e3:.0f} ms; the drive's line bounds it by {drive_bound(robot, t_const):.3f} rad/s")
    print(f"stiffness profile (soft, stiff from t1 + delay = {(result.profile_wind_up + result.profile_delay) * 1e3:.0f} ms, "
          f"t1 = {result.profile_wind_up * 1e3:.0f} ms): peak {v_prof:.3f} rad/s = {v_prof / V_MAX:.2f} v_max at "
          f"t = {(result.profile.t[k_prof] - result.profile.t[0]) * 1e3:.0f} ms")
    print(f"ratio {result.ratio:.3f} (profile over the best constant stiffness)")
    for label, log, k in (("constant", result.constant, k_const), ("profile", result.profile, k_prof)):
        w = work(log, k)
        inertia = float(robot.mass_matrix(np.zeros(1))[0, 0])
        print(f"  {label}: work to the peak {w[0]:.2f} J by the position motor, {w[1]:.2f} J by the stiffness motor; "
              f"the link's kinetic energy there {0.5 * inertia * log.dq[k, 0] ** 2:.2f} J")
    plt = _cli.pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for c, (label, log) in enumerate((("best constant sigma", result.constant), ("soft, then stiff", result.profile))):
        t = log.t - log.t[0]
        ax[0].plot(t, log.dq[:, 0], color=f"C{c}", label=f"{label}: link, peak {peak(log)[0]:.2f} rad/s")
        ax[0].plot(t, log.dtheta[:, 0], "--", color=f"C{c}", lw=0.8, label=f"{label}: position motor")
        ax[1].plot(t, log.theta[:, 1], color=f"C{c}", label=label)
    ax[0].axhline(V_MAX, color="grey", ls=":", lw=0.8, label="v_max")
    _cli.label(ax[0], "speed [rad/s]")
    _cli.finish(ax[1], "t [s]", "sigma [rad]", f"A throw: peak link speed, soft then stiff over the best constant stiffness: {result.ratio:.2f}",
                args.out / "via_throw.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
