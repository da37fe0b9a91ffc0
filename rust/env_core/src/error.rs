//! The crate's error types: every failure is a value that names its cause, never a panic.

use std::fmt;

/// A configuration value that is out of range or inconsistent with another.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// Dotted path of the offending field, e.g. `camera.width_px`.
    pub field: String,
    pub message: String,
}

impl ConfigError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: field.into(), message: message.into() }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid config field `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for ConfigError {}

/// Everything that can go wrong in the simulation core.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An action or other per-step input that cannot be used (NaN, wrong length, ...).
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// A buffer handed in by the caller has the wrong size.
    #[error("buffer `{name}` has length {got}, expected {expected}")]
    BufferShape { name: &'static str, got: usize, expected: usize },
    /// The external force estimator (e.g. the FFPM model) failed.
    #[error("force estimator: {0}")]
    Estimator(String),
    /// The episode is over and must be reset before it is stepped again.
    #[error("the episode has ended; call reset() before step()")]
    NeedsReset,
    /// An allocation sized by the config or the caller (plate, camera, env count) was refused.
    #[error("out of memory: {what} needs {} MB more than the system would give", bytes.div_ceil(1 << 20))]
    OutOfMemory { what: String, bytes: usize },
}

pub type Result<T, E = EnvError> = std::result::Result<T, E>;
