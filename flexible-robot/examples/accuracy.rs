//! Accuracy and cost of the plant's integrator on every shipped robot (INTEGRATOR.md).
//!
//! ```sh
//! cargo run --release -p flexible-robot --example accuracy -- ROBOT REF_FILE [METHOD:STEPS_PER_MS,...]
//! ```
//!
//! ROBOT: scara | puma560 | chain12 | ur5. The reference (classic RK4 at 1 µs, 15 s) is computed
//! once and kept in REF_FILE (raw little-endian f64), then reused. Each METHOD:K (etd or rk4,
//! K internal steps per 1 ms) is run and compared with it and with its own half step; the
//! error is INTEGRATOR.md's: the largest over the 5n outputs of max_t |s − s_ref| / max_t |s_ref|.
//!
//! `DETAIL=1` also prints each output's largest magnitude in the reference and each
//! output's error; `TRACE=1` the running largest error of the worst output at a few times
//! (where in the run the error builds up). This one example serves every study of
//! INTEGRATOR.md; the scenarios and the error measure are `flexible_robot::accuracy`'s (the
//! SCARA from rest under a voltage step, the other robots about a static equilibrium), which the
//! test of every shipped robot's internal step uses too.
use std::time::Instant;

use flexible_robot::accuracy::{self, COMMUNICATION_STEP as H, STEPS};
use flexible_robot::*;

fn robot(name: &str) -> RobotDescription {
    RobotDescription::shipped(name).unwrap_or_else(|| {
        let names = RobotDescription::SHIPPED.join(", ");
        eprintln!("unknown robot `{name}` ({names})");
        std::process::exit(2);
    })
}

/// The scenario's outputs at this method and internal step, and the time per 1 ms step (ns).
fn run(name: &str, method: IntegrationMethod, internal_step: f64) -> (Vec<f64>, f64) {
    let settings = IntegratorSettings {
        method,
        max_internal_step: internal_step,
    };
    let start = Instant::now();
    let out = accuracy::run(robot(name), settings, STEPS).expect("the scenario runs");
    (out, start.elapsed().as_nanos() as f64 / STEPS as f64)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: accuracy ROBOT REF_FILE [etd:K,rk4:K,...]");
        std::process::exit(2);
    }
    let name = args[1].as_str();
    let path = std::path::Path::new(&args[2]);
    let reference: Vec<f64> = match std::fs::read(path) {
        Ok(bytes) => bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect(),
        Err(_) => {
            let t = Instant::now();
            // ACCURACY_REFERENCE=etd:K: a quicker ETDRK4 reference at 1/K ms instead.
            let (method, step) = match std::env::var("ACCURACY_REFERENCE") {
                Ok(s) => match s.strip_prefix("etd:").and_then(|k| k.parse::<f64>().ok()) {
                    Some(k) => (IntegrationMethod::ExponentialRk4, H / k),
                    None => {
                        eprintln!("ACCURACY_REFERENCE must be etd:K (got `{s}`)");
                        std::process::exit(2);
                    }
                },
                Err(_) => (IntegrationMethod::Rk4, 1e-6),
            };
            let (r, _) = run(name, method, step);
            let bytes: Vec<u8> = r.iter().flat_map(|v| v.to_le_bytes()).collect();
            std::fs::write(path, bytes).expect("write the reference");
            eprintln!("reference {method:?} at {step:e} s: {:?}", t.elapsed());
            r
        }
    };
    let width = reference.len() / STEPS;
    let n = width / 5;
    let label = |c: usize| accuracy::output_name(c, n);
    let detail = std::env::var_os("DETAIL").is_some();
    let trace = std::env::var_os("TRACE").is_some();
    if detail {
        let maxima: Vec<String> = (0..width)
            .map(|c| {
                let m = reference
                    .iter()
                    .skip(c)
                    .step_by(width)
                    .fold(0.0f64, |m, v| m.max(v.abs()));
                format!("{}={m:.3e}", label(c))
            })
            .collect();
        println!("largest magnitudes: {}", maxima.join(" "));
    }
    for item in args
        .get(3)
        .map(|s| s.split(',').collect())
        .unwrap_or(vec![])
    {
        let Some((m, k)) = item.split_once(':') else {
            eprintln!("`{item}`: expected METHOD:STEPS_PER_MS");
            std::process::exit(2);
        };
        let method = match m {
            "rk4" => IntegrationMethod::Rk4,
            "etd" => IntegrationMethod::ExponentialRk4,
            other => {
                eprintln!("unknown method `{other}` (etd, rk4)");
                std::process::exit(2);
            }
        };
        let k: usize = k.parse().expect("steps per ms");
        let h = H / k as f64;
        let (out, ns) = run(name, method, h);
        let (e, c) = accuracy::relative_error(&out, &reference, width);
        let (half, _) = run(name, method, h / 2.0);
        let (e2, c2) = accuracy::relative_error(&out, &half, width);
        println!(
            "{name} {m} h={:.4} ms: error {e:.2e} ({}), halving {e2:.2e} ({}), {ns:.0} ns/step",
            h * 1e3,
            label(c),
            label(c2)
        );
        if detail {
            let each: Vec<String> = accuracy::output_errors(&out, &reference, width)
                .iter()
                .enumerate()
                .map(|(c, e)| format!("{}={e:.1e}", label(c)))
                .collect();
            println!("  per output: {}", each.join(" "));
        }
        if trace {
            let mut line = format!("  {} over time:", label(c));
            for ms in [10usize, 100, 1000, 3000, 5000, 10_000, 15_000] {
                let worst = (0..ms)
                    .map(|k| (out[k * width + c] - reference[k * width + c]).abs())
                    .fold(0.0, f64::max);
                line += &format!(" t={ms}ms {worst:.2e}");
            }
            println!("{line}");
        }
    }
}
