//! The `stability` command: bad input is a clear error with a non-zero exit; `--json` writes
//! the numbers.

mod common;

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs the binary. Under wine (tests/wine/cargo-test-windows.sh) creating the process now and
/// then fails before it starts (seen once in fmi-export's child-process test: os error 1359):
/// the spawn alone is retried, at most three times; a run that happened is never retried.
fn run(args: &[&str]) -> Output {
    let mut attempt = 1;
    loop {
        match Command::new(env!("CARGO_BIN_EXE_stability"))
            .args(args)
            .output()
        {
            Ok(output) => return output,
            Err(e) if attempt < 3 => {
                eprintln!("spawning the binary failed ({e}), attempt {attempt}: again");
                attempt += 1;
                std::thread::sleep(std::time::Duration::from_millis(500));
            }
            Err(e) => panic!("spawning the binary failed {attempt} times: {e}"),
        }
    }
}

fn fails_with(args: &[&str], needle: &str) {
    let out = run(args);
    assert!(!out.status.success(), "{args:?} succeeded");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(needle),
        "{args:?}: stderr {err:?} lacks {needle:?}"
    );
}

#[test]
fn bad_input_is_a_clear_error() {
    fails_with(&["--step", "0"], "communication step h must be positive");
    fails_with(
        &["--step", "-1e-3"],
        "communication step h must be positive",
    );
    fails_with(&["--q11", "-1"], "must be positive definite");
    fails_with(
        &["--q11", "1", "--q12", "2", "--q22", "1"],
        "must be positive definite",
    );
    fails_with(&["--kp", "0"], "`kp`");
    fails_with(&["--k1", "-0.4"], "`k1`");
    fails_with(&["--alpha", "1,2"], "one adaptation gain per joint");
    fails_with(&["--alpha", "200,600,-5,400"], "alpha[3]");
    fails_with(
        &["--robot", "/nonexistent/robot.toml"],
        "cannot read robot description",
    );
}

/// A 1-joint robot keeps the unoptimised test fast; the JSON has the documented keys.
#[test]
fn json_report_has_the_schema() {
    let dir = std::env::temp_dir().join(format!("stability-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let robot: PathBuf = dir.join("one.toml");
    std::fs::write(&robot, common::ONE_JOINT).unwrap();
    let json = dir.join("out.json");
    let out = run(&[
        "--robot",
        robot.to_str().unwrap(),
        "--alpha",
        "20",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("the same code the Plant FMU runs"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["schema"], "stability-report/1");
    assert_eq!(v["step"], 1e-3);
    assert_eq!(v["gains"]["k1"], 0.4);
    assert_eq!(v["state_names"].as_array().unwrap().len(), 7);
    let rho = v["nominal"]["spectral_radius"].as_f64().unwrap();
    assert!(rho < 1.0, "alpha = 20 on one joint is stable: {rho}");
    assert!(v["windows_others_at_nominal"][0]["intervals"][0]["lower"]["value"].is_f64());
    assert!(v["uniform_scale"]["intervals"].is_array());
    assert_eq!(v["design"]["strictly_stable"], true);
    assert!(
        v["design"]["closed_loop"]["spectral_radius"]
            .as_f64()
            .unwrap()
            < 1.0
    );
    std::fs::remove_dir_all(&dir).ok();
}
