//! `stability`: the linear stability analysis of docs/MODEL.md §6 as a command.
//!
//! ```text
//! cargo run --release -p stability                       # table on stdout
//! cargo run --release -p stability -- --json out.json    # and every number as JSON
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use controllers::dafc::{DafcParams, Symmetric2};
use flexible_robot::RobotDescription;
use stability::{AnalysisConfig, Error, StabilityAnalysis};

/// Linear stability of the flexible-joint robot under decentralised DAFCs, sampled as the FMUs
/// run it (docs/MODEL.md §2, §6): paper-gain eigenvalues, per-joint and uniform windows of the
/// adaptation gain, and a stable design.
#[derive(Debug, Parser)]
#[command(version)]
struct Cli {
    /// Robot description (TOML, flexible-robot schema); default: the paper's SCARA.
    #[arg(long, value_name = "FILE")]
    robot: Option<PathBuf>,
    /// Communication step h (s).
    #[arg(
        long,
        value_name = "H",
        default_value_t = 1e-3,
        allow_hyphen_values = true
    )]
    step: f64,
    /// k1 of (14)-(15).
    #[arg(long, default_value_t = DafcParams::default().k1, allow_hyphen_values = true)]
    k1: f64,
    /// kp of (28).
    #[arg(long, default_value_t = DafcParams::default().kp, allow_hyphen_values = true)]
    kp: f64,
    /// kd of (28).
    #[arg(long, default_value_t = DafcParams::default().kd, allow_hyphen_values = true)]
    kd: f64,
    /// Q[1,1] of (28).
    #[arg(long, default_value_t = DafcParams::default().q.m11, allow_hyphen_values = true)]
    q11: f64,
    /// Q[1,2] of (28).
    #[arg(long, default_value_t = DafcParams::default().q.m12, allow_hyphen_values = true)]
    q12: f64,
    /// Q[2,2] of (28).
    #[arg(long, default_value_t = DafcParams::default().q.m22, allow_hyphen_values = true)]
    q22: f64,
    /// Nominal adaptation gains, one per joint (default: the paper's 200,600,500,400 on the
    /// SCARA; required for a robot with another number of joints).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    alpha: Option<Vec<f64>>,
    /// Trajectory start q0, one per joint (default: 0, docs/MODEL.md §3).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q0: Option<Vec<f64>>,
    /// T (s): horizon of the resolved-band criterion (docs/MODEL.md §3: t_f = 15 s).
    #[arg(long, default_value_t = 15.0, allow_hyphen_values = true)]
    horizon: f64,
    /// A: largest growth of an unresolved resonance accepted over T (resolved-band criterion).
    #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
    max_amplification: f64,
    /// Skip the sensitivity of the strict uniform window to the step (h = 0.1 … 2 ms).
    #[arg(long)]
    no_step_sensitivity: bool,
    /// k1 values at which the window of the resonance's joint is also reported
    /// (default 0.025,0.05,0.1,0.2,0.4).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    k1_sensitivity: Option<Vec<f64>>,
    /// Skip the k1 sensitivity.
    #[arg(long)]
    no_k1_sensitivity: bool,
    /// Write every number as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

fn run(cli: Cli) -> Result<(), Error> {
    let mut config = AnalysisConfig::paper();
    if let Some(path) = &cli.robot {
        config.robot = RobotDescription::from_file(path)?;
    }
    let n = config.robot.joint_count();
    config.q0 = cli.q0.unwrap_or_else(|| vec![0.0; n]);
    config.step = cli.step;
    config.kp = cli.kp;
    config.kd = cli.kd;
    config.k1 = cli.k1;
    config.q = Symmetric2::new(cli.q11, cli.q12, cli.q22);
    config.horizon = cli.horizon;
    config.max_amplification = cli.max_amplification;
    if cli.no_step_sensitivity {
        config.step_sensitivity.clear();
    }
    if let Some(k1s) = cli.k1_sensitivity {
        config.k1_sensitivity = k1s;
    }
    if cli.no_k1_sensitivity {
        config.k1_sensitivity.clear();
    }
    match cli.alpha {
        Some(a) => config.alpha = a,
        None if n != config.alpha.len() => {
            return Err(Error::AlphaCount {
                expected: n,
                got: 0,
            });
        }
        None => {}
    }
    let analysis = StabilityAnalysis::new(config)?;
    let report = analysis.run()?;
    let stdout = std::io::stdout();
    report
        .write_table(&mut stdout.lock())
        .map_err(|source| Error::Io {
            path: "<stdout>".into(),
            source,
        })?;
    if let Some(path) = cli.json {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(&path, text + "\n").map_err(|source| Error::Io { path, source })?;
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stability: error: {e}");
            ExitCode::FAILURE
        }
    }
}
