//! The 15 s SCARA closed loop (Trajectory -> Dafc -> Plant, the stability analysis's stable design
//! α = (16.795, 16.910, 16.602, 31.487), h = 1 ms) in-process through the FMI layer: the three
//! models as `fmi_export::Instance`s, driven with the calls and the exact sample-and-hold order of
//! the project's fmpy master (`fjrobot.cosim`, order "sample-hold"): at each t_k read the
//! trajectory's and the plant's outputs, set the controller's inputs, read its `v` (direct
//! feedthrough), set the plant's `v`, then doStep(t_k, h) on all three. Row (a) of
//! `tests/python/bench_peers.py`, which runs this binary and adds the error column.
//!
//! `cargo bench -p fmu-plant --bench closed_loop` prints the wall time of each run (instantiate,
//! initialise, 15 000 steps) and their median. Environment: `FJR_BENCH_REPEAT` (runs, default 5),
//! `FJR_BENCH_TRACE=FILE` (also write q, dq, v at every t_k of the last run as little-endian f64,
//! 12 per row).
use std::time::Instant;

use fmi_export::testing::NamedInstance;
use fmi_export::{Model, Status};

/// The stable design of the stability analysis (`tests/python/fixtures/stability-report-h1ms.json`).
const ALPHA: [f64; 4] = [
    16.795178787795425,
    16.910337486857003,
    16.601886198276144,
    31.487213692782387,
];
const N: usize = 4;
const H: f64 = 1e-3;
const STEPS: usize = 15_000;

fn names(base: &str) -> Vec<String> {
    (1..=N).map(|i| format!("{base}[{i}]")).collect()
}

fn refs<M: Model>(fmu: &NamedInstance<M>, base: &str) -> Vec<u32> {
    names(base).iter().map(|n| fmu.vr(n)).collect()
}

fn ok(status: Status, what: &str) {
    assert_eq!(status, Status::Ok, "{what}");
}

/// One 15 s run; returns the rows (q, dq, v) at t_0 .. t_N when `trace` is set.
fn run(trace: bool) -> Vec<[f64; 3 * N]> {
    let mut traj = NamedInstance::<fmu_trajectory::Trajectory>::new();
    let mut ctrl = NamedInstance::<fmu_dafc::DafcFmu>::new();
    let mut plant = NamedInstance::<fmu_plant::Plant>::new();
    for (name, a) in names("alpha").iter().zip(ALPHA) {
        ctrl.set(name, a);
    }
    let (t_q, t_dq) = (refs(&traj, "q_ref"), refs(&traj, "dq_ref"));
    let c_in: Vec<u32> = ["q_ref", "dq_ref", "q", "dq"]
        .iter()
        .flat_map(|b| refs(&ctrl, b))
        .collect();
    let c_v = refs(&ctrl, "v");
    let p_v = refs(&plant, "v");
    let p_out: Vec<u32> = ["q", "dq"].iter().flat_map(|b| refs(&plant, b)).collect();
    ok(traj.instance.exit_initialization_mode(), "trajectory init");
    ok(ctrl.instance.exit_initialization_mode(), "controller init");
    ok(plant.instance.exit_initialization_mode(), "plant init");

    let (mut u, mut y, mut v) = ([0.0; 4 * N], [0.0; 2 * N], [0.0; N]);
    let mut rows = Vec::with_capacity(if trace { STEPS + 1 } else { 0 });
    for k in 0..=STEPS {
        // exchange at t_k in dependency order (sample-and-hold)
        ok(traj.instance.get_real(&t_q, &mut u[..N]), "get q_ref");
        ok(
            traj.instance.get_real(&t_dq, &mut u[N..2 * N]),
            "get dq_ref",
        );
        ok(plant.instance.get_real(&p_out, &mut y), "get q, dq");
        u[2 * N..].copy_from_slice(&y);
        ok(ctrl.instance.set_real(&c_in, &u), "set controller inputs");
        ok(ctrl.instance.get_real(&c_v, &mut v), "get v");
        ok(plant.instance.set_real(&p_v, &v), "set v");
        if trace {
            let mut row = [0.0; 3 * N];
            row[..2 * N].copy_from_slice(&y);
            row[2 * N..].copy_from_slice(&v);
            rows.push(row);
        }
        if k == STEPS {
            break;
        }
        let t = k as f64 * H;
        ok(traj.instance.do_step(t, H), "trajectory doStep");
        ok(ctrl.instance.do_step(t, H), "controller doStep");
        ok(plant.instance.do_step(t, H), "plant doStep");
    }
    rows
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` runs it once as a check.
    let check_only = std::env::args().skip(1).all(|a| a != "--bench");
    let repeat: usize = std::env::var("FJR_BENCH_REPEAT")
        .ok()
        .map(|s| s.parse().expect("FJR_BENCH_REPEAT: a whole number"))
        .unwrap_or(5)
        .max(1);
    let trace = std::env::var_os("FJR_BENCH_TRACE");
    let repeat = if check_only { 1 } else { repeat };
    let mut times = Vec::with_capacity(repeat);
    let mut rows = Vec::new();
    for i in 0..repeat {
        let t0 = Instant::now();
        let r = run(trace.is_some() && i + 1 == repeat);
        times.push(t0.elapsed().as_secs_f64());
        if !r.is_empty() {
            rows = r;
        }
    }
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    println!(
        "closed_loop_scara_15s_in_process: median {median:.4} s over {repeat} runs ({STEPS} steps, {:.2} µs per step); runs (s): {times:.4?}",
        median / STEPS as f64 * 1e6
    );
    println!("{{\"median_s\": {median}, \"runs_s\": {times:?}}}");
    if let Some(path) = trace {
        let bytes: Vec<u8> = rows
            .iter()
            .flat_map(|r| r.iter().flat_map(|x| x.to_le_bytes()))
            .collect();
        std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("writing {path:?}: {e}"));
    }
}
