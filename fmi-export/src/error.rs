//! The error a model returns from its trait methods; the layer logs its `Display` through the
//! importer's logger and answers `fmi2Error`.

/// Why a model could not configure, initialize, compute its outputs or step.
#[non_exhaustive]
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// Outputs or a step were asked for before [`Model::initialize`](crate::Model::initialize)
    /// built the model (the layer's state machine prevents this; a model reports it rather than
    /// panicking).
    #[error("the model has not been initialized")]
    NotInitialized,

    /// A configuration or parameter value the model cannot work with; the message names it.
    #[error("{0}")]
    Invalid(String),

    /// An error of the model's own mathematics (a controller's, a plant's), shown as it is.
    #[error(transparent)]
    Model(Box<dyn std::error::Error + Send + Sync + 'static>),
}

impl ModelError {
    /// Wraps an error of the model's mathematics: `.map_err(ModelError::model)?`.
    pub fn model(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        ModelError::Model(Box::new(error))
    }

    /// A configuration or parameter the model rejects, with a message naming it.
    pub fn invalid(message: impl Into<String>) -> Self {
        ModelError::Invalid(message.into())
    }
}

impl From<String> for ModelError {
    fn from(message: String) -> Self {
        ModelError::Invalid(message)
    }
}

impl From<&str> for ModelError {
    fn from(message: &str) -> Self {
        ModelError::Invalid(message.into())
    }
}
