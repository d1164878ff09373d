//! Cost of the plant at the settings its FMU takes by default (the robot file's
//! `max_internal_step`, else the integrator's default): one 1 ms communication step and the
//! 15 s constant-voltage run (15000 steps), for the SCARA (4 joints, 1 ms), the Puma 560 (6,
//! 0.1 ms) and the synthetic 12-joint chain (1/6 ms), each at the step that meets
//! INTEGRATOR.md's accuracy criteria. Figures are recorded in INTEGRATOR.md.
//!
//! `cargo bench -p flexible-robot --bench plant`
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use flexible_robot::{FlexibleJointPlant, IntegratorSettings, Robot, RobotDescription};

const H: f64 = 1e-3;

/// The plant of `description` after 1 s of constant voltages, and those voltages
/// (the SCARA's are those of INTEGRATOR.md; the others: ±1 V alternating, small enough to
/// stay in a moderate motion).
fn warmed_up(description: RobotDescription) -> (FlexibleJointPlant, Vec<f64>) {
    let settings = settings(&description);
    let n = description.joint_count();
    let v: Vec<f64> = if n == 4 {
        vec![2.0, 2.0, -1.0, 0.1]
    } else {
        (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect()
    };
    let mut plant = FlexibleJointPlant::new(Robot::new(description).unwrap(), settings).unwrap();
    let phi = vec![0.0; n];
    for _ in 0..1000 {
        plant.advance(H, &v, &phi).unwrap();
    }
    (plant, v)
}

/// The Plant FMU's default settings for this robot.
fn settings(description: &RobotDescription) -> IntegratorSettings {
    IntegratorSettings {
        max_internal_step: description
            .max_internal_step
            .unwrap_or(IntegratorSettings::DEFAULT_MAX_INTERNAL_STEP),
        ..IntegratorSettings::default()
    }
}

fn bench(c: &mut Criterion) {
    for (label, description) in [
        ("scara_4", RobotDescription::scara()),
        ("puma560_6", RobotDescription::puma560()),
        ("chain_12", RobotDescription::chain12()),
    ] {
        let n = description.joint_count();
        let phi = vec![0.0; n];
        let (plant, v) = warmed_up(description.clone());
        let mut group = c.benchmark_group(label);
        let mut stepping = plant.clone();
        let start = stepping.state().clone();
        // One communication step, cycling over the second [1 s, 2 s] of the run so that the
        // measured state stays representative however many iterations criterion takes.
        let mut count = 0usize;
        group.bench_function("advance_1ms", |b| {
            b.iter(|| {
                if count.is_multiple_of(1000) {
                    stepping.restore(&start).unwrap();
                }
                count += 1;
                stepping.advance(black_box(H), black_box(&v), &phi).unwrap();
            });
        });
        group.sample_size(10);
        group.bench_function("run_15s", |b| {
            b.iter(|| {
                let mut p = FlexibleJointPlant::new(
                    Robot::new(description.clone()).unwrap(),
                    settings(&description),
                )
                .unwrap();
                for _ in 0..15_000 {
                    p.advance(H, &v, &phi).unwrap();
                }
                black_box(p.state().x[0])
            });
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
