//! The RNEA and its analytic derivatives for an outside check (tests/python/test_rnea_derivatives.py
//! compares them with Pinocchio's `computeRNEADerivatives`).
//!
//! ```sh
//! cargo run --release -q -p flexible-robot --example rnea_derivatives -- ROBOT.toml < states
//! ```
//!
//! Each input line holds 3n numbers, q, q', q'' (whitespace-separated); each output line holds
//! τ (n), then ∂τ/∂q and ∂τ/∂q' (n × n each, row-major: entry (i, j) = ∂τ_i/∂x_j), every
//! number printed so that it reads back to the same f64. A malformed line is an error (exit 1,
//! naming the line).
use std::io::{BufRead, Write};

use flexible_robot::{RneaDerivatives, Robot, RobotDescription, rnea, rnea_derivatives};

fn main() {
    let usage = "usage: rnea_derivatives ROBOT.toml < lines of q q' q''";
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let robot = match RobotDescription::from_file(&path).map(Robot::new) {
        Ok(Ok(robot)) => robot,
        Ok(Err(e)) | Err(e) => {
            eprintln!("rnea_derivatives: {path}: {e}");
            std::process::exit(1);
        }
    };
    let n = robot.joint_count();
    let mut ws = robot.workspace();
    let mut d = RneaDerivatives::new(&robot);
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    for (number, line) in std::io::stdin().lock().lines().enumerate() {
        let line = line.unwrap_or_else(|e| {
            eprintln!("rnea_derivatives: stdin: {e}");
            std::process::exit(1)
        });
        if line.trim().is_empty() {
            continue;
        }
        let values: Result<Vec<f64>, _> = line.split_whitespace().map(str::parse).collect();
        let values = match values {
            Ok(v) if v.len() == 3 * n => v,
            _ => {
                eprintln!(
                    "rnea_derivatives: line {}: expected {} numbers (q, q', q'')",
                    number + 1,
                    3 * n
                );
                std::process::exit(1);
            }
        };
        let (q, rest) = values.split_at(n);
        let (dq, ddq) = rest.split_at(n);
        let tau = rnea(&robot, &mut ws, q, dq, ddq).clone();
        let (jq, jv) = rnea_derivatives(&robot, &mut d, q, dq, ddq).expect("n-long slices");
        let mut fields: Vec<String> = tau.iter().map(|x| format!("{x:?}")).collect();
        for m in [jq, jv] {
            for i in 0..n {
                fields.extend((0..n).map(|j| format!("{:?}", m[(i, j)])));
            }
        }
        writeln!(out, "{}", fields.join(" ")).expect("stdout");
    }
}
