//! The FMI 2.0 co-simulation C API, written once for every model of the project.
//!
//! A model is a plain Rust type implementing [`Model`]: its variable table, how it initializes and
//! how it steps. This crate supplies everything else: the state machine with an allowed-states
//! check in every entry point ([`fsm`]), status handling and logging through the importer's
//! logger ([`Instance`]), get/set by value reference, `fmi2Reset`, FMU state with a portable,
//! versioned serialization ([`snapshot`]), the model description with its content GUID
//! ([`model_description()`]), and the C symbols themselves ([`export_fmu!`], [`ffi`]), each guarded
//! against NULL pointers and panics.
//!
//! Model crates contain no `unsafe` and no C types: they call `fmi_export::export_fmu!(MyModel);`.

mod built;
pub mod describe;
mod error;
pub mod ffi;
pub mod fmi3;
pub mod fsm;
mod instance;
mod model;
#[cfg(test)]
mod mutation_tests;
pub mod resource_uri;
pub mod snapshot;
#[cfg(test)]
mod test_model;
pub mod testing;
mod values;

#[cfg(test)]
#[global_allocator]
static COUNTING: testing::CountingAllocator = testing::CountingAllocator;

pub use built::{Built, Rebuild};
pub use error::ModelError;
pub use instance::{FmuType, Instance, LOG_CATEGORIES, Log, StatusKind};
pub use model::{
    BooleanRef, IntegerRef, Interface, Model, RealRef, RealVector, Role, VariableRef, Variables,
};
pub use model_description::{self as description, DefaultExperiment, ModelDescription};
pub use values::Values;

/// `fmi2Status`, ordered from best to worst.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(i32)]
pub enum Status {
    Ok = 0,
    Warning = 1,
    Discard = 2,
    Error = 3,
    Fatal = 4,
    Pending = 5,
}

/// The model description of `M` for a configuration: the model's interface plus what this layer
/// declares (log categories, capability flags). The binary derives its GUID from this same value.
pub fn model_description<M: Model>(config: &M::Config) -> ModelDescription {
    let interface = M::interface(config);
    ModelDescription {
        model_name: interface.model_name,
        description: interface.description,
        author: env!("CARGO_PKG_AUTHORS").replace(':', ", "),
        version: env!("CARGO_PKG_VERSION").into(),
        copyright: format!(
            "Copyright (c) 2026 {}",
            env!("CARGO_PKG_AUTHORS").replace(':', ", ")
        ),
        license: env!("CARGO_PKG_LICENSE").into(),
        generation_tool: concat!("fmi-export ", env!("CARGO_PKG_VERSION")).into(),
        co_simulation: model_description::CoSimulation {
            model_identifier: M::model_identifier(config).into(),
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
        },
        log_categories: LOG_CATEGORIES
            .iter()
            .map(|(name, description)| model_description::LogCategory {
                name: (*name).into(),
                description: (*description).into(),
            })
            .collect(),
        default_experiment: interface.default_experiment,
        variables: interface.variables.list().to_vec(),
    }
}

#[cfg(test)]
mod identity_tests {
    use crate::test_model::Integrator;

    /// The author (and copyright holder) of every FMU, FMI 2.0 and 3.0 alike, is the workspace's
    /// `authors` in the root Cargo.toml, its one home: the crate inherits it (`authors.workspace
    /// = true`), so a change there changes every model description.
    #[test]
    fn the_author_is_the_workspace_cargo_toml_authors() {
        let manifest =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml"))
                .expect("the workspace manifest");
        let line = manifest
            .lines()
            .skip_while(|l| l.trim() != "[workspace.package]")
            .find(|l| l.trim_start().starts_with("authors"))
            .expect("[workspace.package] authors");
        let authors: Vec<&str> = line.split('"').skip(1).step_by(2).collect();
        assert!(!authors.is_empty(), "{line}");
        let description = crate::model_description::<Integrator>(&());
        assert_eq!(description.author, authors.join(", "));
        assert_eq!(
            description.copyright,
            format!("Copyright (c) 2026 {}", authors.join(", "))
        );
        let own =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml")).unwrap();
        assert!(own.contains("authors.workspace = true"));
    }
}
