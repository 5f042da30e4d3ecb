//! The error of a setting that failed validation. Its own module, below both `config` and
//! `observation` (which validate settings), so that neither imports the other for it.

/// A configuration field that failed validation, with what is wrong and how to fix it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("invalid setting `{field}`: {message}")]
pub struct ConfigError {
    /// The offending field, as written in a config file (e.g. `params.v_max`).
    pub field: String,
    /// What is wrong and what to do instead.
    pub message: String,
}

impl ConfigError {
    /// A new error for `field`.
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}
