//! The 15 s SCARA closed loop (Trajectory -> Dafc with the `stable` preset -> Plant, h = 1 ms)
//! through the built FMUs' C ABI, as a C master runs it: `fmi_host` unpacks `Trajectory.fmu`,
//! `Dafc.fmu` and `Plant.fmu`, loads their libraries at run time and calls `fmi2Instantiate`,
//! `fmi2SetupExperiment`, `fmi2EnterInitializationMode`, `fmi2SetReal` (the preset's values, read
//! from `resources/stable.ssv` of `ClosedLoop-Dafc.ssp`), `fmi2ExitInitializationMode`, then at
//! each t_k the exact sample-and-hold exchange of the project's fmpy master (`fjrobot.cosim`,
//! order "sample-hold"): get the trajectory's and the plant's outputs, set the controller's
//! inputs, get its `v` (direct feedthrough), set the plant's `v`, then `fmi2DoStep(t_k, h)` on all
//! three. Row (a) of `tests/python/bench_peers.py`, which runs this binary and adds the error
//! column.
//!
//! `cargo bench -p fmi-host --bench closed_loop` prints, per run, the whole call (unpack, load,
//! instantiate, initialise, 15 000 steps, free), the stepping alone and the whole call's CPU
//! time, and their medians. The FMUs come from `$FJR_FMU_DIR` (a relative path is taken from the
//! workspace root), else `target/fmu` of the workspace; missing, the bench says which command
//! builds them and exits non-zero. Environment: `FJR_BENCH_REPEAT` (runs, default
//! 5), `FJR_BENCH_TRACE=FILE` (also write q, dq, v at every t_k of the last run as little-endian
//! f64, 12 per row).
use std::io::Read;
use std::path::Path;
use std::time::Instant;

use fmi_host::{Fmu, HostError, Instance};

const N: usize = 4;
const H: f64 = 1e-3;
const STOP: f64 = 15.0;
const STEPS: usize = 15_000;
const PRESET: &str = "stable";

type Error = Box<dyn std::error::Error>;

fn names(base: &str) -> Vec<String> {
    (1..=N).map(|i| format!("{base}[{i}]")).collect()
}

fn vrs(fmu: &Fmu, bases: &[&str]) -> Result<Vec<u32>, HostError> {
    bases
        .iter()
        .flat_map(|b| names(b))
        .map(|n| fmu.real_vr(&n))
        .collect()
}

/// The Real parameters of the preset `name` of an SSP (`resources/<name>.ssv`) and the step of
/// its `org.fjrobot.preset` annotation.
fn read_preset(ssp: &Path, name: &str) -> Result<(Vec<(String, f64)>, f64), Error> {
    use quick_xml::events::Event;
    if !ssp.is_file() {
        return Err(HostError::NotBuilt {
            path: ssp.to_owned(),
        }
        .into());
    }
    let mut zip = zip::ZipArchive::new(std::fs::File::open(ssp)?)?;
    let entry = format!("resources/{name}.ssv");
    let mut text = String::new();
    zip.by_name(&entry)
        .map_err(|e| format!("{}: {entry}: {e}", ssp.display()))?
        .read_to_string(&mut text)?;
    let mut reader = quick_xml::Reader::from_str(&text);
    let (mut values, mut step, mut parameter) = (Vec::new(), None, None);
    let attr = |e: &quick_xml::events::BytesStart, key: &str| -> Result<Option<String>, Error> {
        Ok(match e.try_get_attribute(key)? {
            Some(a) => Some(
                a.normalized_value(quick_xml::XmlVersion::default())?
                    .into_owned(),
            ),
            None => None,
        })
    };
    loop {
        match reader.read_event()? {
            Event::Start(e) | Event::Empty(e) => match e.local_name().as_ref() {
                "Parameter" => parameter = attr(&e, "name")?,
                "Real" => {
                    let (Some(p), Some(v)) = (parameter.take(), attr(&e, "value")?) else {
                        return Err(
                            format!("{entry}: an ssv:Real outside a named Parameter").into()
                        );
                    };
                    values.push((p, v.parse::<f64>()?));
                }
                "Experiment" => step = attr(&e, "stepSize")?.map(|s| s.parse()).transpose()?,
                _ => {}
            },
            Event::Eof => break,
            _ => {}
        }
    }
    let step = step.ok_or_else(|| format!("{entry}: no org.fjrobot.preset step"))?;
    Ok((values, step))
}

struct Fmus {
    trajectory: Fmu,
    controller: Fmu,
    plant: Fmu,
}

impl Fmus {
    fn open(dir: &Path) -> Result<Self, HostError> {
        Ok(Self {
            trajectory: Fmu::open(&dir.join("Trajectory.fmu"))?,
            controller: Fmu::open(&dir.join("Dafc.fmu"))?,
            plant: Fmu::open(&dir.join("Plant.fmu"))?,
        })
    }
}

fn initialised<'a>(fmu: &'a Fmu, name: &str, params: &[(u32, f64)]) -> Result<Instance<'a>, Error> {
    let mut instance = fmu.instantiate(name)?;
    instance.setup_experiment(0.0, Some(STOP))?;
    instance.enter_initialization_mode()?;
    let (vr, value): (Vec<u32>, Vec<f64>) = params.iter().copied().unzip();
    instance.set_real(&vr, &value)?;
    instance.exit_initialization_mode()?;
    Ok(instance)
}

/// The times of one run (s): the whole call, the stepping alone, and the whole call's CPU time.
struct Times {
    whole: f64,
    stepping: f64,
    cpu: Option<f64>,
}

/// One 15 s run: its times and the rows q, dq, v at t_0 .. t_N if `trace`.
fn run(
    dir: &Path,
    preset: &[(String, f64)],
    trace: bool,
) -> Result<(Times, Vec<[f64; 3 * N]>), Error> {
    let cpu = fmi_host::process_cpu_time();
    let start = Instant::now();
    let fmus = Fmus::open(dir)?;
    let (trajectory, controller, plant) = (&fmus.trajectory, &fmus.controller, &fmus.plant);
    let params = preset
        .iter()
        .map(|(n, v)| Ok((controller.real_vr(n)?, *v)))
        .collect::<Result<Vec<_>, HostError>>()?;
    let mut traj = initialised(trajectory, "trajectory", &[])?;
    let mut ctrl = initialised(controller, "controller", &params)?;
    let mut plnt = initialised(plant, "plant", &[])?;
    let t_out = vrs(trajectory, &["q_ref", "dq_ref"])?;
    let c_in = vrs(controller, &["q_ref", "dq_ref", "q", "dq"])?;
    let c_v = vrs(controller, &["v"])?;
    let p_v = vrs(plant, &["v"])?;
    let p_out = vrs(plant, &["q", "dq"])?;

    let (mut u, mut v) = ([0.0; 4 * N], [0.0; N]);
    let mut rows = Vec::with_capacity(if trace { STEPS + 1 } else { 0 });
    let stepping = Instant::now();
    for k in 0..=STEPS {
        // exchange at t_k in dependency order (sample-and-hold)
        traj.get_real(&t_out, &mut u[..2 * N])?;
        plnt.get_real(&p_out, &mut u[2 * N..])?;
        ctrl.set_real(&c_in, &u)?;
        ctrl.get_real(&c_v, &mut v)?;
        plnt.set_real(&p_v, &v)?;
        if trace {
            let mut row = [0.0; 3 * N];
            row[..2 * N].copy_from_slice(&u[2 * N..]);
            row[2 * N..].copy_from_slice(&v);
            rows.push(row);
        }
        if k == STEPS {
            break;
        }
        let t = k as f64 * H;
        traj.do_step(t, H)?;
        ctrl.do_step(t, H)?;
        plnt.do_step(t, H)?;
    }
    let stepping = stepping.elapsed().as_secs_f64();
    for instance in [&mut traj, &mut ctrl, &mut plnt] {
        instance.terminate()?;
    }
    drop((traj, ctrl, plnt));
    drop(fmus);
    let times = Times {
        whole: start.elapsed().as_secs_f64(),
        stepping,
        cpu: cpu.zip(fmi_host::process_cpu_time()).map(|(a, b)| b - a),
    };
    Ok((times, rows))
}

fn median(values: &[f64]) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted[sorted.len() / 2]
}

fn bench() -> Result<(), Error> {
    // `cargo bench` passes `--bench`; `cargo test --benches` runs it once as a check.
    let check_only = std::env::args().skip(1).all(|a| a != "--bench");
    let repeat: usize = match std::env::var("FJR_BENCH_REPEAT") {
        Ok(s) => s
            .parse()
            .map_err(|_| format!("FJR_BENCH_REPEAT={s:?}: not a whole number"))?,
        Err(_) => 5,
    };
    let repeat = if check_only { 1 } else { repeat.max(1) };
    let trace = std::env::var_os("FJR_BENCH_TRACE");
    // cargo runs a bench in its package's folder, not where `cargo bench` was typed: a relative
    // FJR_FMU_DIR is taken from the workspace root, as the default is.
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::var_os("FJR_FMU_DIR")
        .map(|d| workspace.join(d))
        .unwrap_or_else(|| workspace.join("target/fmu"));
    let ssp = dir.join("ClosedLoop-Dafc.ssp");
    let (preset, step) = read_preset(&ssp, PRESET)?;
    if step != H {
        return Err(format!(
            "{}: preset {PRESET} is for h = {step} s, this loop runs h = {H} s",
            ssp.display()
        )
        .into());
    }
    let (mut whole, mut loops, mut cpus, mut rows) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for i in 0..repeat {
        let (times, r) = run(&dir, &preset, trace.is_some() && i + 1 == repeat)?;
        whole.push(times.whole);
        loops.push(times.stepping);
        cpus.extend(times.cpu);
        if !r.is_empty() {
            rows = r;
        }
    }
    let (w, l) = (median(&whole), median(&loops));
    let cpu = if cpus.len() == repeat {
        format!("{}", median(&cpus))
    } else {
        "null".into()
    };
    println!(
        "closed_loop_scara_15s_c_abi: FMUs in {}; median over {repeat} runs: whole call {w:.4} s, stepping {l:.4} s ({STEPS} steps, {:.2} µs per step)",
        dir.canonicalize().unwrap_or_else(|_| dir.clone()).display(),
        l / STEPS as f64 * 1e6
    );
    println!(
        "  runs, whole (s): {whole:.4?}; stepping (s): {loops:.4?}; CPU time of the whole call (s): {cpus:.4?}"
    );
    println!(
        "{{\"median_s\": {w}, \"runs_s\": {whole:?}, \"loop_s\": {loops:?}, \"cpu_s\": {cpus:?}, \"median_cpu_s\": {cpu}}}"
    );
    if let Some(path) = trace {
        let bytes: Vec<u8> = rows
            .iter()
            .flat_map(|r| r.iter().flat_map(|x| x.to_le_bytes()))
            .collect();
        std::fs::write(&path, bytes).map_err(|e| format!("writing {path:?}: {e}"))?;
    }
    Ok(())
}

fn main() {
    if let Err(e) = bench() {
        eprintln!("closed_loop: {e}");
        std::process::exit(1);
    }
}
