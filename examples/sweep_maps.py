"""The paper's three controllers as robustness maps: K_P × an unknown payload on the VSA Panda.

Each cell is one run (``vsa_pin.sweep``, a process per core): the controller is built on the
spec as written, the plant carries a payload at panda_link8 that the controller does not
know, and a push at 0.5 s tests the pose. A spring passing its range ends the run, as it
would switch a real joint off. The maps colour the steady-state error |q − q_d| over the last
10 % of the run; a crossed cell failed (switched off, diverged), a circled one had not
settled by the end (still swinging).

What they show:
* (66) never fails: it settles at the offset of the payload it does not know, falling as K_P
  rises, and at q_d without payload at every gain (with a payload at the highest gain the
  lightly damped arm is still swinging slowly at the end);
* (65) fails below its gain bound (footnote 6, 29.8 N m/rad on the Panda): there it does not
  settle, and misses q_d by tenths of a radian even without a payload;
* (67) fails once K_P passes the stiffness of its springs (the wrist's start at 40 N m/rad,
  the others' at 150): the springs leave their range.

Writes sweep_maps.png (next to this script unless --out is given) and, with --table, the
table. Run:  python examples/sweep_maps.py [--duration 12] [--kp 15,60,300] [--payload 0,1] [--workers N]
[--table sweep.parquet] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable
from pathlib import Path

import _cli  # examples/_cli.py: the options every example shares
import numpy as np

import vsa_pin
from vsa_pin import controllers
from vsa_pin.plotting import UNSETTLED, sweep_map

ROOT = Path(__file__).resolve().parents[1]
KP = [float(k) for k in np.geomspace(15.0, 1000.0, 7)]  # [N m/rad]
PAYLOAD = [0.0, 0.5, 1.0, 2.0]  # [kg]
KD = 30.0  # [N m s/rad]
CONTROLLERS = {"link-side": "(66) link-side equivalent", "motor-pd": "(65) motor PD", "link-pd": "(67) link PD"}


def scenario(controller: str, duration: float) -> vsa_pin.Scenario:
    """One cell's run, without its K_P and payload mass (the sweep sets them)."""
    push = vsa_pin.Impulse(0.5, 0.55, [0.0, 5.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    return vsa_pin.Scenario(str(ROOT / "robots" / "panda.yaml"), controller, kd=KD, duration=duration,
                            perturbation={"payload_frame": "panda_link8"}, events=(push,) if push.t1 <= duration else ())


def run(duration: float, workers: int | None = None, kp=KP, payload=PAYLOAD):  # type: ignore[no-untyped-def]
    """The three sweeps: {controller: table}."""
    return {c: vsa_pin.sweep(scenario(c, duration), {"kp": kp, "perturbation.payload_mass": payload}, workers=workers, progress=False)
            for c in CONTROLLERS}


def values(unit: str) -> Callable[[str], list[float]]:
    """An argparse type: 'a,b,c', finite numbers ≥ 0 in ``unit``."""

    def parse(text: str) -> list[float]:
        try:
            out = [float(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected numbers a,b,c in {unit} (got {text!r})") from None
        if not out or not all(np.isfinite(v) and v >= 0 for v in out):
            raise argparse.ArgumentTypeError(f"expected finite numbers ≥ 0 in {unit}, a,b,c (got {text!r})")
        return out

    return parse


def options(ap: argparse.ArgumentParser) -> None:
    """This script's own options."""
    ap.add_argument("--kp", type=values("N m/rad"), default=KP, metavar="A,B,...",
                    help="the K_P axis [N m/rad] (default: 7 values from 15 to 1000, geometric)")
    ap.add_argument("--payload", type=values("kg"), default=PAYLOAD, metavar="A,B,...",
                    help=f"the unknown payload axis [kg] (default {','.join(f'{m:g}' for m in PAYLOAD)})")
    ap.add_argument("--workers", type=int, metavar="N", help="processes (default: every core)")
    ap.add_argument("--table", type=Path, metavar="FILE", help="also write the three tables into one .parquet or .csv file "
                    "(its folder is created if missing; a rerun replaces it)")


def check(ap: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse bad --workers and --table before anything runs, and make the table's folder."""
    if args.workers is not None and args.workers < 1:
        ap.error(f"--workers {args.workers}: give at least 1 process")
    if args.table is not None:
        if args.table.suffix.lower() not in (".parquet", ".csv"):
            ap.error(f"--table {args.table}: unsupported file type '{args.table.suffix}'; --table writes: .parquet, .csv")
        _cli.prepare(ap, args.table.parent, [args.table.name], option="--table")


def main(argv: list[str] | None = None) -> int:
    args = _cli.parse(__doc__, 12.0, argv, outputs=["sweep_maps.png"], options=options, check=check)
    tables = run(args.duration, args.workers, kp=args.kp, payload=args.payload)
    robot = vsa_pin.load_robot(ROOT / "robots" / "panda.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", controllers.GainBelowBoundWarning)
        bound = controllers.MotorPDController(robot, 1.0, 1.0, robot.default_pose()).minimum_gain()
    plt = _cli.pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
    for ax, (name, df) in zip(axes, tables.items()):
        failed = df["status"].ne("ok") | df["verdict"].isin(["stopped", "diverged"])
        restless = df["verdict"].isin(UNSETTLED) & ~failed
        bare = df[df["perturbation.payload_mass"] == 0.0]
        print(f"{CONTROLLERS[name]}: {int(failed.sum())} of {len(df)} cells failed"
              + (f", at K_P = {sorted(set(df.loc[failed, 'kp'].round(1)))}" if failed.any() else "")
              + f"; {int(restless.sum())} not settled"
              + (f" (K_P = {sorted(set(df.loc[restless, 'kp'].round(1)))})" if restless.any() else "")
              + f"; without payload the error is {bare['steady_state_error'].min():.1e} to {bare['steady_state_error'].max():.1e} rad")
        errors = df.loc[df["status"].isin(["error", "lost"]), "error"].dropna()
        if len(errors):
            print(f"  {len(errors)} run(s) ended in an error, not a verdict on the controller, e.g. {errors.iloc[0]}")
        sweep_map(df, "kp", "perturbation.payload_mass", "steady_state_error", ax=ax, title=CONTROLLERS[name], log=True)
        ax.set_xlabel("K_P [N m/rad]")
        ax.set_ylabel("unknown payload [kg]")
    print(f"(65)'s gain bound on the Panda: {bound:.1f} N m/rad")
    fig.suptitle("Steady-state error |q − q_d| [rad] under an unknown payload at panda_link8 (✕: the run failed, ○: not settled)", fontsize=11)
    _cli.save(fig, args.out / "sweep_maps.png")
    if args.table is not None:
        import pandas as pd

        whole = pd.concat([df.assign(controller=name) for name, df in tables.items()], ignore_index=True)
        whole.to_csv(args.table, index=False) if args.table.suffix.lower() == ".csv" else whole.to_parquet(args.table, index=False)
        print(f"table in {args.table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
