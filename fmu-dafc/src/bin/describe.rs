//! Writes the Dafc FMU's model description: `<resources-dir> <output-dir>`.
fn main() -> std::process::ExitCode {
    fmi_export::describe::main::<fmu_dafc::DafcFmu>()
}
