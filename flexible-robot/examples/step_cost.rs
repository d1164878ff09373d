//! Machine-independent cost of one 1 ms plant step, for callgrind.
//!
//! Runs `warm-up` steps, then `steps` more of `advance(1 ms)` followed by `ddq()` (what the
//! Plant FMU's doStep does besides copying outputs), on the robot given by name. Instructions
//! per step = difference of the totals of two runs with different `steps`, divided by the
//! difference of the step counts:
//!
//! ```sh
//! cargo build --release -p flexible-robot --example step_cost
//! for s in 1000 2000; do
//!   valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.$s \
//!     target/release/examples/step_cost scara $s 2>&1 | grep 'refs'
//! done
//! ```
//!
//! The internal step is the robot file's `max_internal_step` where it has one (what the Plant
//! FMU uses by default), else the integrator's default (1 ms); a fourth argument (s) overrides
//! it.
//!
//! Inputs: the SCARA scenario of INTEGRATOR.md (v = 2, 2, −1, 0.1 V); the Puma 560 and the
//! 12-joint chain: ±1 V alternating by joint (as in benches/plant.rs).
use flexible_robot::{FlexibleJointPlant, IntegratorSettings, Robot, RobotDescription};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage =
        "usage: step_cost scara|puma560|chain12|ur5 STEPS [WARM_UP_STEPS [INTERNAL_STEP_S]]";
    let Some(description) = args.get(1).and_then(|name| RobotDescription::shipped(name)) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let parse = |i: usize, default: Option<usize>| -> usize {
        match args.get(i) {
            Some(s) => s.parse().unwrap_or_else(|_| {
                eprintln!("{usage}: `{s}` is not a step count");
                std::process::exit(2)
            }),
            None => default.unwrap_or_else(|| {
                eprintln!("{usage}");
                std::process::exit(2)
            }),
        }
    };
    let steps = parse(2, None);
    let warm_up = parse(3, Some(1000));
    let n = description.joint_count();
    let v: Vec<f64> = if n == 4 {
        vec![2.0, 2.0, -1.0, 0.1]
    } else {
        (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect()
    };
    let phi = vec![0.0; n];
    let internal_step = match args.get(4) {
        Some(s) => s.parse().unwrap_or_else(|_| {
            eprintln!("{usage}: `{s}` is not a step in seconds");
            std::process::exit(2)
        }),
        None => description
            .max_internal_step
            .unwrap_or(IntegratorSettings::DEFAULT_MAX_INTERNAL_STEP),
    };
    let settings = IntegratorSettings {
        max_internal_step: internal_step,
        ..IntegratorSettings::default()
    };
    let robot = Robot::new(description).expect("shipped robot is valid");
    let mut plant = FlexibleJointPlant::new(robot, settings).unwrap_or_else(|e| {
        eprintln!("{usage}: {e}");
        std::process::exit(2)
    });
    let mut checksum = 0.0;
    for k in 0..warm_up + steps {
        plant.advance(1e-3, &v, &phi).unwrap();
        checksum += plant.ddq().unwrap()[0];
        if k + 1 == warm_up {
            checksum = 0.0;
        }
    }
    println!(
        "{steps} steps of 1 ms (internal step {internal_step:e} s), checksum {checksum:e}, q = {:?}, \
         {} coefficient recomputations",
        plant.q(),
        plant.coefficient_recomputations()
    );
}
