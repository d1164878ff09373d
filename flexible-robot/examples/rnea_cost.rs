//! Machine-independent cost of the RNEA and of its derivatives, for callgrind.
//!
//! Runs `count` calls of one kernel on the robot given by name, at a fixed random-looking
//! state (the inputs pass through `black_box`, so nothing is hoisted out of the loop).
//! Instructions per call = difference of the totals of two runs with different `count`,
//! divided by the difference of the counts:
//!
//! ```sh
//! cargo build --release -p flexible-robot --example rnea_cost
//! for c in 10000 20000; do
//!   valgrind --tool=callgrind --callgrind-out-file=/tmp/cg.$c \
//!     target/release/examples/rnea_cost puma560 tangent $c 2>&1 | grep 'refs'
//! done
//! ```
//!
//! Kernels: `rnea` (τ = RNEA(q, q', q''), with the kinematics' sin/cos), `point`
//! (`RneaDerivatives::set_point`: the same recursion keeping its quantities), `tangent` (one
//! directional tangent pass at that point, all joints' directions non-zero), `rnea_tangent`
//! (point + one tangent), `derivatives` (point + the 2n passes of ∂τ/∂q and ∂τ/∂q').
use std::hint::black_box;

use flexible_robot::{RneaDerivatives, Robot, RobotDescription, rnea, rnea_derivatives};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: rnea_cost scara|puma560|chain12|ur5 rnea|point|tangent|rnea_tangent|derivatives COUNT";
    let Some(description) = args.get(1).and_then(|name| RobotDescription::shipped(name)) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let kernel = args.get(2).cloned().unwrap_or_default();
    let count: usize = match args.get(3).map(|s| s.parse()) {
        Some(Ok(c)) => c,
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let robot = Robot::new(description).expect("shipped robot is valid");
    let n = robot.joint_count();
    let state = |scale: f64, phase: f64| -> Vec<f64> {
        (0..n)
            .map(|i| scale * f64::sin(1.7 * i as f64 + phase))
            .collect()
    };
    let (q, dq, ddq) = (state(1.2, 0.3), state(0.8, 1.1), state(2.0, 2.3));
    let (sq, sv) = (state(1.0, 0.7), state(1.0, 1.9));
    let mut ws = robot.workspace();
    let mut d = RneaDerivatives::new(&robot);
    d.set_point(&robot, &q, &dq, Some(&ddq), true).unwrap();
    let mut checksum = 0.0;
    for _ in 0..count {
        let (q, dq, ddq) = (black_box(&q[..]), black_box(&dq[..]), black_box(&ddq[..]));
        let (sq, sv) = (black_box(&sq[..]), black_box(&sv[..]));
        checksum += match kernel.as_str() {
            "rnea" => rnea(&robot, &mut ws, q, dq, ddq)[0],
            "point" => d.set_point(&robot, q, dq, Some(ddq), true).unwrap()[0],
            "tangent" => d.tangent(&robot, sq, sv, None).unwrap()[0],
            "rnea_tangent" => {
                d.set_point(&robot, q, dq, Some(ddq), true).unwrap();
                d.tangent(&robot, sq, sv, None).unwrap()[0]
            }
            "derivatives" => {
                let (jq, jv) = rnea_derivatives(&robot, &mut d, q, dq, ddq).unwrap();
                jq[(0, 0)] + jv[(0, 0)]
            }
            _ => {
                eprintln!("{usage}");
                std::process::exit(2);
            }
        };
    }
    println!("{kernel} x {count}: checksum {checksum:.17e}");
}
