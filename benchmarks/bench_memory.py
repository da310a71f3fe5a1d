"""Memory benchmark: what a long run keeps and how much the process grows, at the default log rate and every cycle.

A 60 s run of (66) on the 7-DoF Panda at 3.33 kHz with a push, each setting in a fresh
process (so one does not inherit the other's memory). Prints, per setting, the log's
samples and bytes (every array, σ and the gains by change) and the growth of the process's
peak resident memory over the run (targets at the defaults: <= 40 MB of log, <= 100 MB of
growth), with the speed.

Run:  python benchmarks/bench_memory.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import json, resource, sys, time
import numpy as np
import vsa_pin
from vsa_pin import controllers as C
seconds, rate = float(sys.argv[1]), sys.argv[2]
log_rate = None if rate == "every" else (vsa_pin.simulation.DEFAULT_LOG_RATE if rate == "default" else float(rate))
robot = vsa_pin.load_robot("panda")
q0 = np.array([0.0, 0.3, 0.0, -1.5, 0.0, 1.8, 0.8])
plant = vsa_pin.Plant(robot, 1 / 3330, on_deflection="ignore")
plant.reset(q0)
ctrl = C.LinkSideController(robot, 20.0, 3.0, q0)
vsa_pin.simulate(plant, ctrl, 0.05, progress=False)  # warm: imports and first calls are not the run's
plant.reset(q0)
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # MB (peak so far)
t0 = time.perf_counter()
log = vsa_pin.simulate(plant, ctrl, seconds, events=[vsa_pin.Impulse(1.0, 1.05, np.full(7, 3.0))], progress=False, log_rate=log_rate)
wall = time.perf_counter() - t0
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
arrays = [getattr(log, f.name) for f in log.__dataclass_fields__.values() if f.name != "meta"]
seen, size = set(), 0
for a in arrays:
    parts = (a.starts, a.values) if isinstance(a, vsa_pin.log.Piecewise) else (a,)
    for p in parts:
        if p is not None and id(p) not in seen:
            seen.add(id(p)); size += p.nbytes
print(json.dumps({"samples": len(log.t), "log_mb": size / 1e6, "growth_mb": after - before, "speed": seconds / wall}))
"""


def measure(seconds: float, rate: str) -> dict[str, float]:
    out = subprocess.run([sys.executable, "-c", CHILD, str(seconds), rate], capture_output=True, text=True, check=True, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated time [s] (default 60)")
    args = ap.parse_args()
    print(f"(66) on the Panda, {args.seconds:g} s at 3.33 kHz with a push; each in a fresh process")
    print(f"  {'log rate':28s} {'samples':>8s} {'log MB':>8s} {'growth MB':>10s} {'x real time':>12s}")
    for name, rate in (("default (500 Hz: every 7th)", "default"), ("every cycle (3330 Hz)", "every")):
        m = measure(args.seconds, rate)
        print(f"  {name:28s} {m['samples']:8d} {m['log_mb']:8.1f} {m['growth_mb']:10.1f} {m['speed']:12.2f}")
    print("targets at the default: log <= 40 MB, growth <= 100 MB")


if __name__ == "__main__":
    main()
