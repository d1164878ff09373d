"""Benchmark: closed-loop runs per second on a LocalCluster of 1 and 2 (or more) workers, and the
scaling efficiency, for the 15 s SCARA loop (DAFC with the stable design, payload varied so that
every run is a different plant; no linear analysis per run).

    python -m fjrobot.study.bench [--runs 16] [--workers 1,2] [--stop-time 15]

Each cluster is started and warmed up first (every worker unpacks the FMUs and does one run);
only the runs after that are timed. Efficiency(N) = rate(N) / (N * rate(1)).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from typing import Sequence

from .runner import prepare
from .spec import StudyError, parse_study
from .task import StudyPlugin, execute, plugin_name


def bench_study(stop_time: float, samples: int, fmu_dir: str | None) -> dict:
    return {
        "name": "bench", "stop_time": stop_time, **({"fmu_dir": fmu_dir} if fmu_dir else {}),
        "controller": [{"name": "dafc-stable", "kind": "dafc", "preset": "stable"}],
        "montecarlo": {"samples": samples, "seed": 1, "param": [
            {"name": "payload", "vars": ["plant.m[4]"], "uniform": [0.5, 1.5]}]},
    }


def rate(prep, workers: int, runs: int) -> tuple[float, float]:
    """(runs/s, seconds) of `runs` runs on a warmed-up LocalCluster of `workers` processes."""
    from distributed import Client, LocalCluster, wait

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster, \
            Client(cluster) as client:
        client.register_plugin(StudyPlugin(prep.blobs, prep.study_id), name=plugin_name(prep.study_id))
        addrs = list(client.scheduler_info()["workers"])
        warm = [client.submit(execute, prep.payloads[k], workers=[a], pure=False) for k, a in enumerate(addrs)]
        wait(warm)
        timed = prep.payloads[len(addrs):len(addrs) + runs]
        t0 = time.perf_counter()
        futures = [client.submit(execute, p, pure=False) for p in timed]
        results = client.gather(futures)
        dt = time.perf_counter() - t0
    failed = [r for r in results if r["status"] != "ok"]
    if failed:
        raise RuntimeError(f"{len(failed)} benchmark runs failed: {failed[0]['error']}")
    return len(timed) / dt, dt


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m fjrobot.study.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", type=int, default=16, help="timed runs per cluster size (default 16)")
    p.add_argument("--workers", default="1,2", help="cluster sizes, comma-separated (default 1,2)")
    p.add_argument("--stop-time", type=float, default=15.0)
    p.add_argument("--fmu-dir")
    args = p.parse_args(argv)
    try:
        sizes = [int(w) for w in args.workers.split(",")]
        if args.runs < 1 or any(w < 1 for w in sizes):
            raise ValueError
    except ValueError:
        print("bench: error: --runs and --workers must be positive integers", file=sys.stderr)
        return 2
    try:
        prep = prepare(parse_study(bench_study(args.stop_time, args.runs + max(sizes), args.fmu_dir)))
    except StudyError as e:
        print(f"bench: error: {e}", file=sys.stderr)
        return 2
    print(f"closed loop: DAFC (stable design) + plant + trajectory, {args.stop_time:g} s at h = 1 ms; "
          f"{args.runs} timed runs per size; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    base = None
    for w in sizes:
        r, dt = rate(prep, w, args.runs)
        base = r if w == sizes[0] and w == 1 else base
        eff = f"  efficiency {r / (w * base):.2f}" if base else ""
        print(f"workers {w}: {r:.3f} runs/s ({dt:.1f} s for {args.runs} runs, {dt / args.runs * w:.2f} s per run per worker){eff}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
