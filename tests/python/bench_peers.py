"""Side by side with a peer: the same 15 s SCARA closed loop, five ways, in one run (issue 14 item 6).

    .venv/bin/python tests/python/bench_peers.py [--fmu-dir DIR] [--repeat 3] [--peer-steps 5e-4,1e-4]
                                                 [--peer-stop-time 15] [--reference FILE] [--json FILE]

The loop: Trajectory (eqs. (41)-(42)) -> DAFC with the SSP's `stable` preset (the stability
analysis's design alpha, docs/MODEL.md §6, computed by build-fmu and read from
ClosedLoop-Dafc.ssp; every row uses the same values) -> Plant (the paper's SCARA, at rest at
t = 0), communication step h = 1 ms, 15 s. Rows:

  (a) rust, C ABI       `cargo bench -p fmi-host --bench closed_loop`: a Rust master that unpacks the
                        same .fmu files, loads their libraries at run time and calls their fmi2*
                        functions as a C master does, in the sample-and-hold order of (b)
  (b) fmpy              fjrobot.cosim.run_scenario, exact sample-and-hold (the report's master)
  (c) libcosim, ecos    fjrobot.libcosim / fjrobot.ecos (Jacobi exchange: one step of delay in v)
  (d) pinocchio + numpy a peer a user might write instead: Pinocchio's ABA (C++, Python
                        bindings) for D(q)^-1 (tau - C q' - g), the 5n-state plant of eqs. (1)-(6)
                        integrated with fixed-step classic RK4 at each of --peer-steps, a vectorised numpy
                        DAFC (eqs. (14)-(21), (31), forward Euler at t_k like the FMU) and the
                        cubic trajectory, in the same sample-and-hold order

Error column: the closed loop's own fine-step reference, i.e. the same sample-and-hold loop
through fmpy with the Plant FMU switched to classic RK4 at a 1 us internal step
(integration_method = 2, max_internal_step = 1e-6; computed once per build of the FMUs, about
1-3 minutes, cached beside --reference under the hash of the FMUs and the SSP). Error
= the largest over the signals q[i], dq[i] (plant outputs) and v[i] (plant input) of
max_t |s(t) - s_ref(t)| / max_t |s_ref(t)|, over all t_k of the run (the measure of
flexible-robot/INTEGRATOR.md, here on the closed loop). Rows (a) and (b) use the Plant's default
integrator; (c) differs also by the exchange's one-step delay, which is a different sampled
system, not an integration error.

Wall time: the whole call (unzip, load, instantiate, initialise, run, collect; the Python
packages are imported before it), median of --repeat runs, in rounds of one run of every row
(so that a change of the machine's load falls on all rows alike), each run in a fresh process
((a): one run of the bench binary, process start not timed). "loop": the stepping alone, where
the master reports it; "CPU": the whole call's CPU time in its process (all threads: steadier
than wall time on a machine shared with other work). Row (d) runs --peer-stop-time seconds
(default the full 15 s); when shorter, its time is scaled to 15 s (the cost per step is
constant) and its error is over that window only: the table says so. A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path[:0] = [str(ROOT / "python"), str(HERE)]  # this checkout's fjrobot and test oracles
N = 4
H = 1e-3
STOP = 15.0
PRESET = "stable"
LOOP_FILES = ("Trajectory.fmu", "Dafc.fmu", "Plant.fmu", "ClosedLoop-Dafc.ssp")
BUILD = "cargo run --release -p build-fmu -- --out target/fmu --platforms native"
MASTERS = ("fmpy", "libcosim", "ecos")
REFERENCE_PLANT = {"integration_method": 2, "max_internal_step": 1e-6}


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "python"), str(HERE), env.get("PYTHONPATH", "")])
    return env


# ---- workers (each in its own process) -------------------------------------------------------


def _signals(res: Any) -> np.ndarray:
    """(N+1, 12): q, dq (plant outputs) and v (plant input) at every t_k."""
    return np.hstack([res.vector("plant", "q"), res.vector("plant", "dq"), res.vector("plant", "v")])


# What each master's process imports before its timed call (a one-time cost of the process, as
# the Rust bench's process start is not timed either).
IMPORTS = {"fmpy": ("fmpy", "fmpy.fmi2"),
           "libcosim": ("fmpy", "libcosimpy.CosimExecution", "libcosimpy.CosimSlave", "libcosimpy.CosimObserver"),
           "ecos": ("fmpy", "ecospy")}


def _worker_master(mode: str, fmu_dir: str, out: str, plant_params: dict[str, Any] | None) -> dict[str, Any]:
    import importlib

    for module in IMPORTS[mode]:
        importlib.import_module(module)
    t0, c0 = time.perf_counter(), time.process_time()
    if mode == "fmpy":
        from fjrobot.cosim import run_scenario

        res = run_scenario("dafc", fmu_dir, stop_time=STOP, step=H, order="sample-hold", preset=PRESET,
                           plant_params=plant_params)
    elif mode == "libcosim":
        from fjrobot.libcosim import run_scenario_libcosim

        res = run_scenario_libcosim("dafc", fmu_dir, stop_time=STOP, step=H, preset=PRESET)
    elif mode == "ecos":
        from fjrobot.ecos import run_scenario_ecos

        res = run_scenario_ecos("dafc", fmu_dir, stop_time=STOP, step=H, preset=PRESET)
    else:
        raise ValueError(mode)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    np.save(out, _signals(res))
    return {"wall": wall, "cpu": cpu, "loop": res.info.get("simulation_wall_time")}


class PeerLoop:
    """Row (d): Pinocchio ABA + RK4 plant, numpy DAFC and trajectory, sample-and-hold at h."""

    def __init__(self, step: float, controller: dict[str, float]) -> None:
        import pinocchio as pin
        from fjrobot.robot import load_robot
        from oracles.refdyn import build_model

        robot = load_robot(ROOT / "flexible-robot" / "robots" / "scara.toml")
        self.pin = pin
        self.model = build_model(robot)
        self.data = self.model.createData()
        m = {k: robot.motor_param(k) for k in ("K", "r", "J", "B", "R", "L", "Kb", "Km")}
        self.K, self.r, self.J, self.B = m["K"], m["r"], m["J"], m["B"]
        self.R, self.L, self.Kb, self.Km = m["R"], m["L"], m["Kb"], m["Km"]
        self.substeps = int(round(H / step))
        if self.substeps < 1 or abs(self.substeps * step - H) > 1e-12 * H:
            raise SystemExit(f"--peer-step {step} must divide h = {H} into whole steps")
        self.dt = H / self.substeps
        # DAFC parameters: the preset's values (docs/MODEL.md §5)
        c = controller
        kp, kd = c["kp"], c["kd"]
        self.k1, self.sigma, self.v_max = c["k1"], c["sigma"], c["v_max"]
        # (28): P of A^T P + P A = -Q with A = [[0, 1], [-kp, -kd]] (q12 enters p11 only, unused)
        q11, q22 = c["Q[1,1]"], c["Q[2,2]"]
        self.p12 = q11 / (2 * kp)
        self.p22 = (q11 / kp + q22) / (2 * kd)
        self.alpha = np.array([c[f"alpha[{i}]"] for i in range(1, N + 1)])
        self.yhat0 = np.array([[c[f"yhat0[{i},{j}]"] for j in range(1, 10)] for i in range(1, N + 1)])
        self.q_end = np.array([np.pi / 2, np.pi / 2, 0.1 * np.pi, np.pi / 2])
        self.t_f = 15.0

    def rhs(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        n = N
        q, dq, th, dth, ia = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:4 * n], x[4 * n:]
        tau_s = self.K * (self.r * th - q)  # (1)
        ddq = self.pin.aba(self.model, self.data, q, dq, tau_s)  # D q'' + C q' + g = tau_s
        ddth = (self.Km * ia - self.B * dth - self.r * tau_s) / self.J  # (2)
        dia = (v - self.R * ia - self.Kb * dth) / self.L  # (3), phi = 0
        return np.concatenate((dq, ddq, dth, ddth, dia))

    def psi(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """(n, 9) fuzzy basis functions of (21), rule 3(a-1)+b, sets N, Z, P (eq. (18))."""

        def mu(x: np.ndarray) -> np.ndarray:
            def pos(s: np.ndarray) -> np.ndarray:
                s = np.clip(s, 0.0, 1.0)
                return np.where(s <= 0.5, 2 * s * s, 1 - 2 * (s - 1) ** 2)

            return np.stack([pos(-x), np.exp(-x * x / (2 * self.sigma ** 2)), pos(x)], axis=1)

        m1, m2 = mu(x1), mu(x2)
        num = (m1[:, :, None] * m2[:, None, :]).reshape(N, 9)
        return num / (m1.sum(axis=1) * m2.sum(axis=1))[:, None]

    def run(self, stop: float) -> np.ndarray:
        steps = int(round(stop / H))
        x = np.zeros(5 * N)
        yhat = self.yhat0.copy()
        int_e = np.zeros(N)
        rows = np.empty((steps + 1, 3 * N))
        dt, rhs = self.dt, self.rhs
        for k in range(steps + 1):
            t = k * H
            tau = min(max(t / self.t_f, 0.0), 1.0)
            q_ref = self.q_end * (3 * tau ** 2 - 2 * tau ** 3)
            dq_ref = self.q_end * (6 * tau - 6 * tau ** 2) / self.t_f if t <= self.t_f else np.zeros(N)
            q, dq = x[:N], x[N:2 * N]
            e = q_ref - q  # (16)
            de = dq_ref - dq
            x1 = e + self.k1 * int_e  # (14)
            x2 = de + self.k1 * e  # (15)
            ps = self.psi(x1, x2)
            v = np.clip((yhat * ps).sum(axis=1), -self.v_max, self.v_max)  # (20), (36)
            rows[k, :2 * N] = x[:2 * N]
            rows[k, 2 * N:] = v
            if k == steps:
                break
            yhat += H * (self.alpha * (x1 * self.p12 + x2 * self.p22))[:, None] * ps  # (31)
            int_e += H * e
            for _ in range(self.substeps):  # classic RK4 with v held
                k1 = rhs(x, v)
                k2 = rhs(x + 0.5 * dt * k1, v)
                k3 = rhs(x + 0.5 * dt * k2, v)
                k4 = rhs(x + dt * k3, v)
                x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return rows


def preset_values(fmu_dir: str) -> dict[str, float]:
    """The controller's values of the SSP's PRESET, as fjrobot.presets reads them."""
    from fjrobot.presets import read_presets

    return dict(read_presets(Path(fmu_dir) / "ClosedLoop-Dafc.ssp")[PRESET].values)


def _worker_peer(step: float, stop: float, out: str, fmu_dir: str) -> dict[str, Any]:
    t0, c0 = time.perf_counter(), time.process_time()
    rows = PeerLoop(step, preset_values(fmu_dir)).run(stop)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    np.save(out, rows)
    return {"wall": wall, "cpu": cpu}


# ---- driver ----------------------------------------------------------------------------------


def _spawn(args: Sequence[str]) -> dict[str, Any]:
    cmd = [sys.executable, __file__, *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env())
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def rel_error(s: np.ndarray, ref: np.ndarray) -> tuple[float, str]:
    """Largest relative error over the 12 signals, and which signal."""
    names = [f"{b}[{i}]" for b in ("q", "dq", "v") for i in range(1, N + 1)]
    scale = np.maximum(np.abs(ref).max(axis=0), 1e-12)
    err = np.abs(s - ref).max(axis=0) / scale
    j = int(np.argmax(err))
    return float(err[j]), names[j]


def reference(fmu_dir: str, path: Path) -> np.ndarray:
    """The RK4 1 us reference loop's signals, cached in `path` under the FMUs' SHA-256 (rebuilt
    FMUs give a new reference)."""
    import hashlib

    digest = hashlib.sha256()
    for name in LOOP_FILES:
        digest.update((Path(fmu_dir) / name).read_bytes())
    path = path.with_name(f"{path.stem}-{digest.hexdigest()[:12]}{path.suffix}")
    if path.is_file():
        return np.load(path)
    print(f"computing the reference (Plant at RK4, 1 us internal step; minutes) -> {path}", file=sys.stderr)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npy")
    _spawn(["--worker", "fmpy", "--fmu-dir", fmu_dir, "--out", str(tmp), "--reference-plant"])
    tmp.replace(path)
    return np.load(path)


def rust_row(repeat: int, fmu_dir: str, out: Path) -> dict[str, Any]:
    """Row (a): the Rust bench on the same FMU files (it builds itself; the FMUs must exist)."""
    env = dict(os.environ, FJR_BENCH_REPEAT=str(repeat), FJR_BENCH_TRACE=str(out), FJR_FMU_DIR=str(Path(fmu_dir).resolve()))
    proc = subprocess.run(["cargo", "bench", "-q", "-p", "fmi-host", "--bench", "closed_loop"], cwd=ROOT,
                          capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"cargo bench -p fmi-host --bench closed_loop failed:\n{proc.stderr[-3000:]}")
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    return {"walls": r["runs_s"], "loops": r["loop_s"], "cpus": r["cpu_s"],
            "rows": np.fromfile(out, dtype="<f8").reshape(-1, 3 * N)}


def _rows(a: argparse.Namespace) -> list[dict[str, Any]]:
    """The rows, each with how to run it once: returns its times {"wall", "loop" (None where the
    master does not report it), "cpu" (None where unknown)} and the path of its signals."""

    def rust(tmp: Path) -> tuple[dict[str, Any], Path]:
        r = rust_row(1, a.fmu_dir, tmp / "rust.bin")
        np.save(tmp / "rust.npy", r["rows"])
        return {"wall": r["walls"][0], "loop": r["loops"][0], "cpu": (r["cpus"] or [None])[0]}, tmp / "rust.npy"

    def master(mode: str) -> Any:
        def once(tmp: Path) -> tuple[dict[str, Any], Path]:
            out = tmp / f"{mode}.npy"
            return _spawn(["--worker", mode, "--fmu-dir", a.fmu_dir, "--out", str(out)]), out
        return once

    def peer(step: float) -> Any:
        def once(tmp: Path) -> tuple[dict[str, Any], Path]:
            out = tmp / f"peer-{step!r}.npy"
            w = _spawn(["--worker", "peer", "--out", str(out), "--fmu-dir", a.fmu_dir, "--peer-step", repr(step),
                        "--peer-stop-time", repr(a.peer_stop_time)])
            return {"wall": w["wall"], "loop": None, "cpu": w["cpu"]}, out
        return once

    repeat, peer_repeat = max(1, a.repeat), max(1, a.peer_repeat or a.repeat)
    rows = [{"row": "(a) rust master, C ABI", "run": rust, "repeat": repeat, "scaled": 1.0}]
    labels = {"fmpy": "(b) fmpy sample-hold", "libcosim": "(c) libcosim", "ecos": "(c) ecos"}
    rows += [{"row": labels[m], "run": master(m), "repeat": repeat, "scaled": 1.0} for m in MASTERS]
    rows += [{"row": f"(d) pinocchio ABA + RK4 {step * 1e3:g} ms + numpy DAFC", "run": peer(step),
              "repeat": peer_repeat, "scaled": STOP / a.peer_stop_time}
             for step in [float(x) for x in a.peer_steps.split(",") if x.strip()]]
    return rows


def measure(a: argparse.Namespace, ref: np.ndarray) -> list[dict[str, Any]]:
    """Every row's runs, in rounds (one run of each row per round), so that a change of the
    machine's load during the run falls on every row alike; the error from each row's last run."""
    rows = _rows(a)
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(max(r["repeat"] for r in rows)):
            for r in rows:
                if i < r["repeat"]:
                    times, out = r["run"](Path(tmp))
                    for key in ("wall", "loop", "cpu"):
                        r.setdefault(f"{key}s", []).append(times[key])
                    r["out"] = np.load(out)
    for r in rows:
        r["err"] = rel_error(r["out"], ref[:r["out"].shape[0]])
        for key in ("loops", "cpus"):
            if None in r[key]:
                r[key] = None
    return rows


def missing_files(fmu_dir: str) -> list[Path]:
    return [Path(fmu_dir) / name for name in LOOP_FILES if not (Path(fmu_dir) / name).is_file()]


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python tests/python/bench_peers.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", default=None)
    ap.add_argument("--repeat", type=int, default=3, help="runs per row (median reported)")
    ap.add_argument("--peer-repeat", type=int, default=None, help="runs of row (d) (default --repeat)")
    ap.add_argument("--peer-steps", default="5e-4,1e-4",
                    help="RK4 steps of the peer (s), comma-separated, each dividing 1 ms: default the largest "
                         "step at about 1e-6 error on this loop (0.5 ms; 1 ms is unstable) and the step at "
                         "about the FMUs' own error (0.1 ms)")
    ap.add_argument("--peer-step", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--peer-stop-time", type=float, default=STOP, help="simulated time of the peer's runs (s)")
    ap.add_argument("--reference", default=str(ROOT / "target" / "bench-peers-reference.npy"))
    ap.add_argument("--json", default=None, help="also write the figures here")
    ap.add_argument("--worker", default=None, choices=MASTERS + ("peer",), help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--reference-plant", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.fmu_dir is None:
        from fjrobot.paths import default_fmu_dir

        a.fmu_dir = str(default_fmu_dir())
    if a.worker == "peer":
        print(json.dumps(_worker_peer(a.peer_step, a.peer_stop_time, a.out, a.fmu_dir)))
        return 0
    if a.worker:
        print(json.dumps(_worker_master(a.worker, a.fmu_dir, a.out, REFERENCE_PLANT if a.reference_plant else None)))
        return 0

    missing = missing_files(a.fmu_dir)
    if missing:
        print(f"bench_peers: missing {', '.join(map(str, missing))}: build the FMUs first with `{BUILD}` "
              "(or give --fmu-dir / FJR_FMU_DIR)", file=sys.stderr)
        return 2
    ref = reference(a.fmu_dir, Path(a.reference))
    load_start = os.getloadavg()[0]
    rows = measure(a, ref)

    base = statistics.median(rows[0]["walls"])
    print(f"SCARA closed loop, {STOP:g} s at h = {H * 1e3:g} ms, DAFC preset {PRESET!r}; median of {a.repeat} runs "
          f"(peer {a.peer_repeat or a.repeat}), in rounds of one run per row; FMUs in {a.fmu_dir}; 1-min load average {load_start:.1f} "
          f"at the start, {os.getloadavg()[0]:.1f} at the end ({os.cpu_count()} cores)")
    print("error: max over q, dq, v of max_t |s - s_ref| / max_t |s_ref| against the same sample-hold loop with "
          "the Plant at RK4 1 us")
    print("wall: the whole call; loop: the stepping alone, where the master reports it ((a), libcosim, ecos); "
          "CPU: the whole call's CPU time in its process (all threads), steadier than wall on a loaded machine")
    print(f"{'implementation':<44} {'wall (s)':>9} {'us/step':>8} {'x (a)':>7} {'loop (s)':>9} {'CPU (s)':>8} "
          f"{'x (a)':>7} {'rel. error':>11}  largest in")
    cpu_base = statistics.median(rows[0]["cpus"]) if rows[0]["cpus"] else None
    for r in rows:
        med = statistics.median(r["walls"]) * r["scaled"]
        loop = f"{statistics.median(r['loops']):>9.3f}" if r.get("loops") else f"{'-':>9}"
        cpu = statistics.median(r["cpus"]) * r["scaled"] if r["cpus"] else None
        cpu_cols = f"{cpu:>8.3f} {cpu / cpu_base:>7.1f}" if cpu is not None and cpu_base else f"{'-':>8} {'-':>7}"
        note = f"  (run {STOP / r['scaled']:g} s, time x{r['scaled']:g}, error over that window)" if r["scaled"] != 1.0 else ""
        print(f"{r['row']:<44} {med:>9.3f} {med / (STOP / H) * 1e6:>8.1f} {med / base:>7.1f} {loop} {cpu_cols} "
              f"{r['err'][0]:>11.2e}  {r['err'][1]}{note}")
    if a.json:
        Path(a.json).write_text(json.dumps(
            [{"row": r["row"], "walls": r["walls"], "loops": r.get("loops"), "cpus": r["cpus"], "scaled": r["scaled"], "error": r["err"][0],
              "largest_in": r["err"][1]}
             for r in rows], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
