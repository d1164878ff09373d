//! Cost of one communication step of each FMU through the FMI layer, as a master pays it:
//! set the inputs, `fmi2DoStep`, get the outputs (the C boundary itself adds only a function call).
//! The plant's own cost without the layer is in `flexible-robot/benches/plant.rs`.
//!
//! `cargo bench -p fmu-plant --bench fmu_step`
use criterion::{Criterion, criterion_group, criterion_main};
use fmi_export::testing::StepLoop;

fn bench(c: &mut Criterion) {
    let input = |j: usize, t: f64| 0.5 * (j as f64 + 1.0) * (3.0 * t).sin() - 0.2;
    let mut plant = StepLoop::<fmu_plant::Plant>::new(1e-3);
    plant.run(1000, input);
    c.bench_function("plant_fmu_scara_1ms_step", |b| {
        b.iter(|| plant.run(1, input))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
