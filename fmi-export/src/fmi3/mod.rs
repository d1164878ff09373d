//! FMI 3.0 co-simulation from the same [`Model`] implementations as FMI 2.0.
//!
//! Only the boundary is FMI 3.0 specific: its C types and entry points ([`ffi`], exported by
//! [`export_fmi3!`](crate::export_fmi3), which [`export_fmu!`](crate::export_fmu) invokes, so every
//! model library carries both function sets), its state machine masks ([`fsm`]), and its model
//! description (array variables, unique value references, an instantiation token; see
//! [`model_description::fmi3`](crate::description::fmi3)). The instance semantics (values, model
//! calls, status handling, FMU state and its serialized format) are the standard-independent
//! [`Instance`](crate::Instance), shared with FMI 2.0: an FMU state serialized by the FMI 2.0 FMU of
//! a model reads back in its FMI 3.0 FMU and vice versa.
//!
//! Not offered: model exchange, scheduled execution, clocks, event mode, early return and
//! intermediate update, directional and adjoint derivatives, output derivatives, configuration
//! mode (there are no structural parameters). Each of those entry points is exported and answers
//! `fmi3Error` with the reason logged.

mod export;
pub mod ffi;
pub mod fsm;
pub mod testing;

use std::path::Path;

use model_description::fmi3::{self as md3, Layout};

use crate::model::Model;
use crate::{ModelDescription, model_description};

/// The FMI 3.0 description of `M` for a configuration: the FMI 2.0 description (the same
/// variables, units, capabilities) and the FMI 3.0 variables that group its vectors into arrays.
pub fn description<M: Model>(config: &M::Config) -> (ModelDescription, Vec<md3::ArrayDecl>) {
    let arrays = M::interface(config).variables.arrays().to_vec();
    (model_description::<M>(config), arrays)
}

/// The FMI 3.0 layout and instantiation token of `M` for a configuration, after the description's
/// checks.
pub fn layout_and_token<M: Model>(config: &M::Config) -> Result<(Layout, String), String> {
    let (description, arrays) = description::<M>(config);
    description
        .check()
        .map_err(|e| format!("the model description does not check out: {e}"))?;
    let layout = md3::layout(&description, &arrays).map_err(|e| e.to_string())?;
    let token = md3::instantiation_token(&description, &layout).map_err(|e| e.to_string())?;
    Ok((layout, token))
}

/// Writes the FMI 3.0 `modelDescription.xml` (and the documentation, as for FMI 2.0) into `out`.
pub fn write_description<M: Model>(resources: &Path, out: &Path) -> Result<(), String> {
    let config = M::configure(Some(resources)).map_err(|e| e.to_string())?;
    let (description, arrays) = description::<M>(&config);
    let xml = md3::to_xml(&description, &arrays).map_err(|e| {
        format!(
            "the FMI 3.0 model description of {} does not check out: {e}",
            M::model_identifier(&config)
        )
    })?;
    crate::describe::write_files::<M>(&config, &xml, out)
}

/// The FMI 3.0 name of a function of the shared instance core, which names its calls after
/// FMI 2.0 (`fmi2GetReal` is `fmi3GetFloat64` here).
pub fn function_name(fmi2: &str) -> String {
    let renamed = match fmi2 {
        "fmi2Instantiate" => "fmi3InstantiateCoSimulation",
        "fmi2GetReal" => "fmi3GetFloat64",
        "fmi2SetReal" => "fmi3SetFloat64",
        "fmi2GetInteger" => "fmi3GetInt32",
        "fmi2SetInteger" => "fmi3SetInt32",
        "fmi2SetupExperiment" => "fmi3EnterInitializationMode",
        "fmi2GetFMUstate" => "fmi3GetFMUState",
        "fmi2SetFMUstate" => "fmi3SetFMUState",
        "fmi2FreeFMUstate" => "fmi3FreeFMUState",
        "fmi2SerializedFMUstateSize" => "fmi3SerializedFMUStateSize",
        "fmi2SerializeFMUstate" => "fmi3SerializeFMUState",
        "fmi2DeSerializeFMUstate" => "fmi3DeserializeFMUState",
        other => return other.replacen("fmi2", "fmi3", 1),
    };
    renamed.into()
}

/// A message of the instance core with its leading function name in FMI 3.0 terms, and the
/// FMI 2.0 status names (`fmi2Error`) as FMI 3.0 ones.
pub fn message(text: &str) -> String {
    let (head, rest) = match text.find(':') {
        Some(at) if text[..at].starts_with("fmi2") && !text[..at].contains(' ') => {
            (function_name(&text[..at]), &text[at..])
        }
        _ => (String::new(), text),
    };
    let rest = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]
        .iter()
        .fold(rest.to_owned(), |s, status| {
            s.replace(&format!("fmi2{status}"), &format!("fmi3{status}"))
        })
        .replace("fmi2DoStep", "fmi3DoStep");
    head + &rest
}

#[cfg(test)]
mod tests;
