"""Sweep benchmark: throughput on 1 and 2 processes and on a Dask LocalCluster, and the per-run overhead.

40 runs of 2 s of (66) on the 7-DoF Panda (K_P from 10 to 400 N m/rad, an unknown 1 kg
payload), each sweep timed whole: pool or cluster start-up, robot builds and shipping the
rows back included; each timed ``--repeat`` times, the fastest kept. The baseline is the same 40 runs one after the other in this process
(``Scenario.run`` and ``metrics.summary``, robots already built). The Dask workers are
forked (``distributed.worker.multiprocessing-method: fork``), so they start warm; spawned
workers add about 0.9 s of start-up (imports) to the cluster. Prints runs per second, the speed-up of 2
processes over 1 (target >= 1.8x) and of a 2-worker Dask LocalCluster over 1 process
(target >= 1.6x), and the overhead per run of the 1-process sweep: its wall time less the runs' own (each
row's ``wall_time``), as a share of one run (target <= 5 %). Also the cost of building a perturbed robot (paid
once per worker and model error).

Run:  python benchmarks/bench_sweep.py [--runs 40] [--seconds 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import vsa_pin
from vsa_pin.scenario import cached_robot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated time of each run [s]")
    ap.add_argument("--repeat", type=int, default=3, help="time each setting this many times, keep the fastest (the VM is noisy)")
    args = ap.parse_args()
    sc = vsa_pin.Scenario("panda", "link-side", kd=30.0, duration=args.seconds,
                          perturbation={"payload_frame": "panda_link8", "payload_mass": 1.0})
    params = {"kp": [float(k) for k in np.linspace(10.0, 400.0, args.runs)]}

    t0 = time.perf_counter()
    cached_robot(sc.spec)
    cached_robot(sc.spec, sc.perturbation)
    build = time.perf_counter() - t0
    def best(job) -> float:  # type: ignore[no-untyped-def]
        times = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            job()
            times.append(time.perf_counter() - t0)
        return min(times)

    def in_process() -> None:
        for kp in params["kp"]:
            vsa_pin.metrics.summary(sc.run(kp=kp))  # what a row holds: the run and its metrics

    alone = best(in_process)
    per_run = alone / args.runs
    print(f"{args.runs} runs of {args.seconds:g} s, (66) on the Panda with an unknown 1 kg payload")
    print(f"  building the nominal and the perturbed robot: {build:.2f} s (once per worker and model error)")
    print(f"  one after the other in this process:   {alone:6.2f} s  ({args.runs / alone:5.1f} runs/s, {per_run:.3f} s per run)")

    timings: dict[int, float] = {}
    spent: dict[int, tuple[float, float]] = {}  # (sweep wall, Σ the runs' own wall time) of the fastest repeat
    for workers in (1, 2):
        def on_pool(workers: int = workers) -> None:
            t0 = time.perf_counter()
            df = vsa_pin.sweep(sc, params, workers=workers, progress=False)
            wall = time.perf_counter() - t0
            assert (df["status"] == "ok").all()
            if workers not in spent or wall < spent[workers][0]:
                spent[workers] = (wall, float(df["wall_time"].sum()))

        timings[workers] = best(on_pool)
        print(f"  sweep, {workers} process(es):              {timings[workers]:6.2f} s  ({args.runs / timings[workers]:5.1f} runs/s)")
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        dask_time = None
        print("  (no Dask: pip install 'vsa-pin[dask]')")
    else:
        import dask

        def on_dask() -> None:
            with dask.config.set({"distributed.worker.multiprocessing-method": "fork"}), LocalCluster(
                n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
            ) as cluster, Client(cluster) as client:
                df = vsa_pin.sweep(sc, params, executor=client.get_executor(), progress=False)
            assert (df["status"] == "ok").all()

        dask_time = best(on_dask)
        print(f"  sweep, Dask LocalCluster of 2 workers: {dask_time:6.2f} s  ({args.runs / dask_time:5.1f} runs/s, cluster start-up included)")
    print(f"\n  2 processes over 1: {timings[1] / timings[2]:.2f}x (target >= 1.8x)")
    if dask_time is not None:
        print(f"  Dask (2 workers) over 1 process: {timings[1] / dask_time:.2f}x (target >= 1.6x)")
    wall, runs_own = spent[1]
    overhead = (wall - runs_own) / args.runs  # what the sweep adds to its runs: pool, shipping, journal, table
    print(f"  overhead per run of the 1-process sweep (its wall time less its runs' own): {overhead * 1e3:.1f} ms "
          f"= {100 * overhead / (runs_own / args.runs):.1f} % of a run (target <= 5 %)")
    print(f"  (against the in-process runs instead: {(timings[1] - alone) / args.runs * 1e3:.1f} ms per run; "
          "run times on this VM vary by about 10 % from one repeat to the next)")


if __name__ == "__main__":
    main()
