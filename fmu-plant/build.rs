//! The `closed_loop` bench links the Trajectory, Dafc and Plant model crates into one process;
//! each exports the same `fmi2*` C entry points (`fmi_export::export_fmu!`), which the bench never
//! calls (it drives the models through `fmi_export::Instance`). Let the linker keep one of each
//! for the benches alone; the FMU libraries themselves are linked as before.
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os == "linux"
        || os == "windows" && std::env::var("CARGO_CFG_TARGET_ENV").as_deref() == Ok("gnu")
    {
        println!("cargo:rustc-link-arg-benches=-Wl,--allow-multiple-definition");
    }
}
