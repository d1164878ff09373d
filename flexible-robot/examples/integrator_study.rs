//! Integrator study behind INTEGRATOR.md: the constant-voltage 15 s scenario on the SCARA,
//! each method/step against a much finer reference.
//!
//! `cargo run --release -p flexible-robot --example integrator_study`
use std::time::Instant;

use flexible_robot::*;

const V: [f64; 4] = [2.0, 2.0, -1.0, 0.1];
const H: f64 = 1e-3;
const STEPS: usize = 15_000;

fn run(method: IntegrationMethod, max_step: f64) -> (Vec<f64>, f64) {
    let settings = IntegratorSettings {
        method,
        max_internal_step: max_step,
    };
    let mut plant = FlexibleJointPlant::new(Robot::scara(), settings).unwrap();
    let n = plant.joint_count();
    let mut out = Vec::with_capacity(STEPS * 5 * n);
    let start = Instant::now();
    for _ in 0..STEPS {
        plant.advance(H, &V, &[0.0; 4]).unwrap();
        out.extend_from_slice(plant.state().x.as_slice());
    }
    let ns = start.elapsed().as_nanos() as f64 / STEPS as f64;
    (out, ns)
}

/// max over outputs of max_t |a − b| / max(max_t |b|, 1e-12).
fn rel_err(a: &[f64], b: &[f64], width: usize) -> (f64, usize) {
    let mut worst = (0.0, 0);
    for c in 0..width {
        let scale = b
            .iter()
            .skip(c)
            .step_by(width)
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-12);
        let diff = a
            .iter()
            .zip(b)
            .skip(c)
            .step_by(width)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        if diff / scale > worst.0 {
            worst = (diff / scale, c);
        }
    }
    worst
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ref_step: f64 = args.get(1).map_or(2e-6, |s| s.parse().unwrap());
    let t = Instant::now();
    let ref_method = if args.get(3).map(|s| s.as_str()) == Some("rk4") {
        IntegrationMethod::Rk4
    } else {
        IntegrationMethod::ExponentialRk4
    };
    let (reference, _) = run(ref_method, ref_step);
    eprintln!(
        "reference {ref_method:?} h={ref_step:e} took {:?}",
        t.elapsed()
    );
    let names = ["q", "dq", "theta_m", "dtheta_m", "i_a"];
    // signal maxima
    for c in 0..20 {
        let m = reference
            .iter()
            .skip(c)
            .step_by(20)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        eprint!("{}[{}]={:.3e} ", names[c / 4], c % 4 + 1, m);
    }
    eprintln!();
    let methods: Vec<(IntegrationMethod, usize)> = args
        .get(2)
        .map(|list| {
            list.split(',')
                .map(|item| {
                    let (m, k) = item.split_once(':').unwrap();
                    let m = match m {
                        "rk4" => IntegrationMethod::Rk4,
                        _ => IntegrationMethod::ExponentialRk4,
                    };
                    (m, k.parse().unwrap())
                })
                .collect()
        })
        .unwrap_or_default();
    for &(method, steps) in &methods {
        let h = H / steps as f64;
        let (out, ns) = run(method, h);
        let (e, c) = rel_err(&out, &reference, 20);
        let (out2, _) = run(method, h / 2.0);
        let (e2, c2) = rel_err(&out, &out2, 20);
        if std::env::var("TRACE").is_ok() {
            for t in [10usize, 100, 1000, 3000, 5000, 10000, 15000] {
                let w = |o: &Vec<f64>| o[(t - 1) * 20 + 7];
                let worst = (0..t)
                    .map(|k| (out[k * 20 + 7] - reference[k * 20 + 7]).abs())
                    .fold(0.0, f64::max);
                print!(
                    "t={}ms dq4 ref={:.6e} d={:.2e} maxd={:.2e} | ",
                    t,
                    w(&reference),
                    w(&out) - w(&reference),
                    worst
                );
            }
            println!();
        }
        if std::env::var("DETAIL").is_ok() {
            for c in 0..20 {
                let (e, _) = rel_err(
                    &out.iter().skip(c).step_by(20).cloned().collect::<Vec<_>>(),
                    &reference
                        .iter()
                        .skip(c)
                        .step_by(20)
                        .cloned()
                        .collect::<Vec<_>>(),
                    1,
                );
                print!("{}[{}]={e:.1e} ", names[c / 4], c % 4 + 1);
            }
            println!();
        }
        println!(
            "{method:?} h={h:.3e} err_vs_ref={e:.3e} ({}[{}]) halving={e2:.3e} ({}[{}]) ns/step={ns:.0}",
            names[c / 4],
            c % 4 + 1,
            names[c2 / 4],
            c2 % 4 + 1
        );
    }
}
