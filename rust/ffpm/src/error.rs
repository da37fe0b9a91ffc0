//! The crate's one error type: every failure is a value that names its cause, never a panic.

use std::path::PathBuf;

/// Everything that can go wrong in `ffpm`.
#[derive(Debug, thiserror::Error)]
pub enum FfpmError {
    /// ONNX Runtime could not be loaded or set up (bad library path, wrong version, already
    /// loaded from another path, not initialised).
    #[error("ONNX Runtime `{}`: {reason}", path.display())]
    Runtime { path: PathBuf, reason: String },
    /// A model file is missing, empty, corrupt, or does not fit the I/O contract.
    #[error("model `{}`: {reason}", path.display())]
    Model { path: PathBuf, reason: String },
    /// Data handed in at run time has the wrong size or shape.
    #[error("shape mismatch: expected {expected}, got {got}")]
    Shape { expected: String, got: String },
    /// A configuration value is out of range or inconsistent.
    #[error("invalid config field `{field}`: {message}")]
    Config { field: String, message: String },
}

impl FfpmError {
    pub(crate) fn model(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Self::Model { path: path.into(), reason: reason.into() }
    }

    pub(crate) fn shape(expected: impl Into<String>, got: impl Into<String>) -> Self {
        Self::Shape { expected: expected.into(), got: got.into() }
    }

    pub(crate) fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Config { field: field.into(), message: message.into() }
    }
}

pub type Result<T, E = FfpmError> = std::result::Result<T, E>;
