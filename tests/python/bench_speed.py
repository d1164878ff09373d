"""Speed of the fmpy closed loop and of `fjrobot report`, the two places a user waits.

    python tests/python/bench_speed.py [--fmu-dir DIR] [--repeat 5] [--fmi 2,3] [--no-report] [--no-loop]
                                       [--baseline PYTHON_DIR] [--report-repeat N] [--json FILE]

Loop: the 15 s SCARA closed loop (Trajectory -> controller -> Plant, 1 ms exact sample-and-hold,
15,000 steps) in this process, over the FMI 2.0 and the FMI 3.0 FMUs (--fmi), each with
`engine="reference"` (per-FMU buffers through fmpy's wrapper methods: the loop as it was before
the direct engine) and with the default `engine="direct"` (python/fjrobot/direct.py), the four
variants interleaved --repeat times. Printed: the stepping alone (the exchange at t_0 and the
15,000 steps; set-up and unpacking excluded), wall seconds best and median, CPU seconds median,
microseconds per step (median), each variant's median wall time over FMI 2.0 direct's, and
whether all variants gave the same bits. The master's own share: the same loop over
the C mock FMUs of tests/python/mockfmu.py (the same variable names and calls, 2 joints,
dynamics of a few flops, built with gcc) costs what the master costs; the rest of the real loop's
time is spent inside the FMUs.

Report: `python -m fjrobot.cli report --fmu-dir DIR --out TMP` in a subprocess from the
repository root, the report run itself (the FMUs and the stability bin already built, as
./report.sh after its set-up): wall seconds, CPU seconds of it and its children, and its phases
from summary.json["timing"]. --baseline PYTHON_DIR times the same command with another version
of the package first on PYTHONPATH, in the same run (e.g. `git archive main python | tar -x -C
/tmp/base` then `--baseline /tmp/base/python`); --report-repeat N alternates the versions N times.

The machine may be shared: the load average is printed with every figure; the CPU seconds are
the steadier number. A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "python"))
sys.path.insert(0, str(Path(__file__).resolve().parent))


def _load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def _stepping(res: Any) -> tuple[float, float]:
    return res.info["stepping_wall_time"], res.info["stepping_cpu_time"]


def _label(fmi_version: int, engine: str) -> str:
    return f"fmi{fmi_version} {engine}"


def bench_loop(fmu_dir: str, controller: str, repeat: int, versions: Sequence[int] = (2, 3)) -> dict[str, Any]:
    """Every (FMI version, engine) `repeat` times, interleaved (a change of load falls on all of
    them alike); per variant the best and the median of the stepping's wall and CPU seconds."""
    from fjrobot.cosim import run_scenario

    out: dict[str, Any] = {"controller": controller, "load_before": _load()}
    variants = [_label(v, e) for v in versions for e in ("reference", "direct")]
    runs: dict[str, list[tuple[float, float, float]]] = {label: [] for label in variants}
    results = {}
    for _ in range(max(1, repeat)):
        for v in versions:
            for engine in ("reference", "direct"):
                res = run_scenario(controller, fmu_dir, v, stop_time=15.0, step=1e-3, engine=engine)
                if res.info["engine"] != engine:
                    raise RuntimeError(f"FMI {v}.0 engine={engine!r} stepped on {res.info['engine']!r}")
                runs[_label(v, engine)].append((*_stepping(res), res.wall_time))
                results[_label(v, engine)] = res
    for label, xs in runs.items():
        n = results[label].time.size - 1
        best = min(xs)
        med_wall, med_cpu = statistics.median(x[0] for x in xs), statistics.median(x[1] for x in xs)
        out[label] = {"stepping_wall": best[0], "stepping_cpu": best[1], "total_wall": best[2], "steps": n,
                      "median_wall": med_wall, "median_cpu": med_cpu, "runs": len(xs),
                      "us_per_step": 1e6 * med_wall / n}
    a = results[variants[0]]
    out["identical"] = all(list(a.values) == list(b.values) and all(a[k].tobytes() == b[k].tobytes() for k in a.values)
                           for b in results.values())
    out["variants"] = variants
    out["load_after"] = _load()
    return out


def bench_master_alone(repeat: int) -> dict[str, Any] | None:
    """The direct loop over the mock FMUs: the master's own cost for 15,000 steps."""
    import mockfmu
    from fjrobot.cosim import simulate_loop
    from fjrobot.ssp import loop_ssp

    if not mockfmu.gcc_available():
        return None
    d = Path(tempfile.mkdtemp(prefix="fjr-bench-mock-"))
    try:
        fmus = {r: mockfmu.build(r, d) for r in ("trajectory", "dafc", "plant")}
        mockfmu.write_ssp(loop_ssp(fmus["dafc"]), mockfmu.loop_connections("dafc"))
        best = {}
        for engine in ("reference", "direct"):
            for _ in range(max(1, repeat)):
                res = simulate_loop(fmus["trajectory"], fmus["dafc"], fmus["plant"], stop_time=15.0, step=1e-3,
                                    controller_params={"kp": 20.0, "kd": 5.0}, engine=engine)
                w, c = _stepping(res)
                if engine not in best or w < best[engine][0]:
                    best[engine] = (w, c)
        return {e: {"stepping_wall": w, "stepping_cpu": c} for e, (w, c) in best.items()}
    finally:
        shutil.rmtree(d, ignore_errors=True)


def bench_report(fmu_dir: str, python_dir: Path) -> dict[str, Any]:
    out_dir = Path(tempfile.mkdtemp(prefix="fjr-bench-report-"))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(python_dir), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "fjrobot.cli", "report", "--fmu-dir", fmu_dir, "--out", str(out_dir)]
    load0 = _load()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        if proc.returncode != 0:
            raise RuntimeError(f"report failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        summary = json.loads((out_dir / "summary.json").read_text())
    finally:
        shutil.rmtree(out_dir, ignore_errors=True)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {"python": str(python_dir), "wall": wall, "cpu": cpu, "load_before": load0, "load_after": _load(),
            "timing": summary.get("timing"),
            "runs": {k: v.get("wall_time") for k, v in summary.get("scenarios", {}).items()},
            "diagnostics": {d["name"]: d.get("wall_time") for d in summary.get("diagnostics", [])}}


def _print_loop(rows: Sequence[dict[str, Any]], master: dict[str, Any] | None) -> None:
    print("\nfmpy closed loop, 15 s SCARA, 1 ms sample-and-hold, 15,000 steps (stepping alone; best and median of "
          "the repeats, the variants interleaved)")
    print(f"{'controller':10s} {'variant':15s} {'best wall':>9s} {'med wall':>9s} {'med CPU':>8s} {'us/step':>8s}"
          f"  {'/ fmi2 direct':>13s}  same bits")
    for r in rows:
        base = r.get("fmi2 direct") or r[r["variants"][-1]]
        for label in r["variants"]:
            x = r[label]
            print(f"{r['controller']:10s} {label:15s} {x['stepping_wall']:9.3f} {x['median_wall']:9.3f} "
                  f"{x['median_cpu']:8.3f} {x['us_per_step']:8.1f}  {x['median_wall'] / base['median_wall']:13.3f}"
                  f"  {'yes' if r['identical'] else 'NO'}")
        for v in (2, 3):
            ref, new = r.get(_label(v, "reference")), r.get(_label(v, "direct"))
            if ref and new:
                print(f"{'':10s} FMI {v}.0 direct over reference: {ref['median_wall'] / new['median_wall']:.2f}x (median "
                      f"wall), {ref['median_cpu'] / new['median_cpu']:.2f}x (median CPU)")
        print(f"{'':10s} {r['load_before']} -> {r['load_after']}")
    if master is None:
        print("master's own share: n/a (no gcc for the mock FMUs)")
        return
    for r in rows:
        for e in ("reference", "direct"):
            m, x = master[e], r.get(_label(2, e))
            if x is None:
                continue
            fmu = max(0.0, x["stepping_cpu"] - m["stepping_cpu"])
            print(f"{r['controller']:10s} fmi2 {e:10s} master {m['stepping_cpu']:.3f} s CPU "
                  f"({100 * m['stepping_cpu'] / x['stepping_cpu']:.0f} %), inside the FMUs {fmu:.3f} s "
                  f"({100 * fmu / x['stepping_cpu']:.0f} %)")


def _print_report(rows: Sequence[dict[str, Any]]) -> None:
    print("\nfjrobot report (15 s, every scenario and diagnostic; FMUs and the stability bin built)")
    for r in rows:
        print(f"  {r['python']}: wall {r['wall']:.1f} s, CPU {r['cpu']:.1f} s (with its children); "
              f"{r['load_before']} -> {r['load_after']}")
        t = r.get("timing")
        if t:
            rend = t.get("render", {})
            figs = sum(v["figures"][1] for v in rend.values())
            csv = sum(v.get("csv", [0, 0])[1] for v in rend.values())
            print(f"    CPU: main process {t['cpu'].get('main', float('nan')):.1f} s (simulations, evidence), "
                  f"children {t['cpu'].get('children', float('nan')):.1f} s (of it figures {figs:.1f} s, CSVs {csv:.1f} s, "
                  f"the rest the stability bins and the workers' start); {t.get('jobs')} workers")
        sims = {**r["runs"], **r["diagnostics"]}
        print("    runs (wall s): " + ", ".join(f"{k} {v:.2f}" for k, v in sims.items() if v is not None))


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python tests/python/bench_speed.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", default=None, help="default: $FJR_FMU_DIR, else target/fmu of the checkout")
    ap.add_argument("--repeat", type=int, default=5, help="loop runs per variant (best and median are printed)")
    ap.add_argument("--fmi", default="2,3", help="FMI versions of the loop (each on both engines)")
    ap.add_argument("--controllers", default="dafc,mfpic")
    ap.add_argument("--no-loop", action="store_true")
    ap.add_argument("--no-report", action="store_true")
    ap.add_argument("--baseline", type=Path, default=None, help="python/ folder of another version to time the report with")
    ap.add_argument("--report-repeat", type=int, default=1,
                    help="report runs per version, the versions alternating (the load changes meanwhile)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    from fjrobot.paths import default_fmu_dir

    fmu_dir = str(Path(a.fmu_dir) if a.fmu_dir else default_fmu_dir())
    doc: dict[str, Any] = {"fmu_dir": fmu_dir, "cpus": os.cpu_count()}
    if not a.no_loop:
        doc["loop"] = [bench_loop(fmu_dir, c, a.repeat, [int(v) for v in a.fmi.split(",")]) for c in a.controllers.split(",") if c]
        doc["master_alone"] = bench_master_alone(a.repeat)
        _print_loop(doc["loop"], doc["master_alone"])
    if not a.no_report:
        versions = ([a.baseline] if a.baseline else []) + [REPO / "python"]
        doc["report"] = [bench_report(fmu_dir, v) for _ in range(max(1, a.report_repeat)) for v in versions]
        _print_report(doc["report"])
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
