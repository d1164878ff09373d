"""Wall time of the closed loop (Trajectory -> controller -> Plant) in fmpy and in libcosim.

    python tests/python/bench_loops.py [--fmu-dir DIR] [--stop-time 15] [--step 0.001]
                                  [--controllers dafc,mfpic] [--repeat 3] [--json FILE]

Each run is a fresh process (so that no master shares a process with another's FMU loader and the
timings do not include warm caches of the other), timing:

  fmpy sample-hold   cosim.simulate_loop, exact sample-and-hold order (the report's runs)
  fmpy delayed       cosim.simulate_loop, Jacobi exchange on libcosim's ns clock
  libcosim           libcosim.simulate_loop_libcosim (fixed-step algorithm, time-series observer)

"total" is the whole call (load, unzip, instantiate, run, collect the results); "loop" is the
stepping alone where the master reports it (libcosim: simulate_until, fmpy: not separated, equals
total). The best of --repeat runs is printed. A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Sequence

MODES = ("fmpy-sample-hold", "fmpy-delayed", "libcosim")


def _worker(mode: str, controller: str, fmu_dir: str, stop: float, step: float) -> dict[str, Any]:
    t0 = time.perf_counter()
    if mode == "libcosim":
        from fjrobot.libcosim import run_scenario_libcosim

        res = run_scenario_libcosim(controller, fmu_dir, stop_time=stop, step=step)
        loop = res.info["simulation_wall_time"]
        phases = res.info.get("timing")
    else:
        from fjrobot.cosim import run_scenario

        order = "sample-hold" if mode == "fmpy-sample-hold" else "delayed"
        res = run_scenario(controller, fmu_dir, stop_time=stop, step=step, order=order,
                           time_grid="ns" if order == "delayed" else "float")
        loop = res.wall_time
        phases = None
    total = time.perf_counter() - t0
    q = res.vector("plant", "q")
    return {"mode": mode, "controller": controller, "total": total, "loop": loop, "steps": int(res.time.size - 1),
            "final_q": [float(x) for x in q[-1]], "phases": phases}


def run(fmu_dir: str, controllers: Sequence[str], stop: float, step: float, repeat: int) -> list[dict[str, Any]]:
    env = dict(os.environ)
    pkg_root = str(Path(__file__).resolve().parents[2] / "python")  # when not pip-installed
    env["PYTHONPATH"] = os.pathsep.join([pkg_root, env.get("PYTHONPATH", "")])
    rows = []
    for controller in controllers:
        for mode in MODES:
            best = None
            for _ in range(max(1, repeat)):
                cmd = [sys.executable, __file__, "--worker", mode, "--controllers", controller,
                       "--fmu-dir", fmu_dir, "--stop-time", repr(stop), "--step", repr(step)]
                proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
                if proc.returncode != 0:
                    raise RuntimeError(f"{mode} {controller} failed:\n{proc.stderr[-2000:]}")
                r = json.loads(proc.stdout.strip().splitlines()[-1])
                if best is None or r["total"] < best["total"]:
                    best = r
            rows.append(best)
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python tests/python/bench_loops.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", default=None)
    ap.add_argument("--stop-time", type=float, default=15.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--controllers", default="dafc,mfpic")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=None, help="also write the figures here")
    ap.add_argument("--worker", default=None, choices=MODES, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.fmu_dir is None:
        from fjrobot.cosim import default_fmu_dir

        a.fmu_dir = str(default_fmu_dir())
    controllers = [c.strip() for c in a.controllers.split(",") if c.strip()]
    if a.worker:
        print(json.dumps(_worker(a.worker, controllers[0], a.fmu_dir, a.stop_time, a.step)))
        return 0
    rows = run(a.fmu_dir, controllers, a.stop_time, a.step, a.repeat)
    print(f"closed loop, {a.stop_time:g} s at h = {a.step * 1e3:g} ms ({rows[0]['steps']} steps), best of {a.repeat}, "
          f"FMUs in {a.fmu_dir}")
    print(f"{'controller':<10} {'master':<18} {'total (s)':>10} {'loop (s)':>10} {'steps/s':>10} {'x realtime':>10}")
    for r in rows:
        print(f"{r['controller']:<10} {r['mode']:<18} {r['total']:>10.3f} {r['loop']:>10.3f} "
              f"{r['steps'] / r['loop']:>10.0f} {a.stop_time / r['loop']:>10.1f}")
    for r in rows:
        if r.get("phases"):
            print(f"  {r['controller']} {r['mode']} phases (s): " + ", ".join(f"{k} {v:.3f}" for k, v in r["phases"].items()))
    if a.json:
        Path(a.json).write_text(json.dumps({"stop_time": a.stop_time, "step": a.step, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
