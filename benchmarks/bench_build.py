"""Build benchmark: a clean build of the compiled kernel, against the kernel of another revision in the same run.

Each build runs ``setup.py build_ext`` from a clean checkout of its revision (``git worktree``, in a
temporary folder; the installed package and its kernel are not touched) with ``VSA_PIN_BUILD_JOBS``
compilers at once (default: 2, one per core here). Prints per build the wall time, the CPU time of
its compilers and linker, and the largest compiler's peak memory, then the ratio of the wall times
(aim on two cores: ≤ 60 s and ≤ 1.5 GB per compiler). Builds alternate, ``--repeat`` times each, so
that a machine's slow spell touches both.

Run:  python benchmarks/bench_build.py [--against 242f6e3] [--repeat 1] [--jobs 2]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BEFORE = "242f6e3"
"""The kernel before every controller ran in it: (66) alone, one motor per joint, no frames, no link jerk."""


def checkout(rev: str, into: Path) -> Path:
    """A clean work tree of ``rev`` (committed files only) in ``into``."""
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-f", str(into), rev], check=True,
                   capture_output=True, text=True)
    return into


def build(tree: Path, jobs: int) -> tuple[float, float, float]:
    """(wall [s], CPU of the compilers and the linker [s], largest compiler's peak memory [GB]) of a clean build."""
    out = Path(tempfile.mkdtemp(prefix="vsa_pin_build_"))
    env = dict(os.environ, VSA_PIN_BUILD_JOBS=str(jobs))
    env.pop("VSA_PIN_PURE_PYTHON", None)
    # a child that waits for the build: its children's usage is the build's alone
    probe = ("import resource, subprocess, sys, time; t = time.perf_counter(); "
             "p = subprocess.run(sys.argv[1:], capture_output=True, text=True); w = time.perf_counter() - t; "
             "u = resource.getrusage(resource.RUSAGE_CHILDREN); "
             "print(p.returncode, w, u.ru_utime + u.ru_stime, u.ru_maxrss); sys.stderr.write(p.stdout[-3000:] + p.stderr[-3000:])")
    cmd = [sys.executable, "-c", probe, sys.executable, "setup.py", "-q", "build_ext", "--force",
           "--build-temp", str(out / "temp"), "--build-lib", str(out / "lib")]
    p = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    shutil.rmtree(out, ignore_errors=True)
    code, wall, cpu, rss = p.stdout.split()
    built = int(code) == 0 and "installing without the compiled kernel" not in p.stderr
    if not built:
        raise SystemExit(f"the kernel of {tree} did not build:\n{p.stderr}")
    return float(wall), float(cpu), int(rss) / 1e6  # ru_maxrss is in KB on Linux


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default=BEFORE, help="the revision to build beside HEAD (default: %(default)s)")
    ap.add_argument("--repeat", type=int, default=1, help="builds of each, alternating")
    ap.add_argument("--jobs", type=int, default=2, help="compilers at once (VSA_PIN_BUILD_JOBS)")
    args = ap.parse_args()
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], check=True, capture_output=True,
                          text=True).stdout.strip()
    base = Path(tempfile.mkdtemp(prefix="vsa_pin_trees_"))
    trees = {}
    try:
        for rev in (head, args.against):
            trees[rev] = checkout(rev, base / rev)
        print(f"clean builds of the kernel, {args.jobs} compilers at once on {os.cpu_count()} cores "
              f"(aim: <= 60 s wall and <= 1.5 GB per compiler on two cores)")
        print(f"  {'revision':10} {'wall s':>8} {'CPU s':>8} {'peak GB':>8}")
        best: dict[str, float] = {}
        for _ in range(args.repeat):
            for rev, tree in trees.items():
                wall, cpu, rss = build(tree, args.jobs)
                best[rev] = min(best.get(rev, float("inf")), wall)
                print(f"  {rev:10} {wall:8.1f} {cpu:8.1f} {rss:8.2f}", flush=True)
        print(f"HEAD {head} builds in {best[head] / best[args.against]:.2f}x the wall time of {args.against} "
              f"(fastest of {args.repeat} each)")
    finally:
        for tree in trees.values():
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], capture_output=True)
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    t0 = time.perf_counter()
    main()
    print(f"({time.perf_counter() - t0:.0f} s)")
