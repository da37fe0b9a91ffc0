//! The seam for learned force estimates (FFPM + EWRC): an estimator outside this crate sees
//! each new camera frame with the F/T reading that arrived with it, and the envs whose source
//! is `External` observe its estimate. This crate knows nothing of ONNX.

/// A batched force estimator for the N envs of a `VecEnv` (or the one of an `Episode`).
pub trait ExternalEstimator {
    /// The envs in `env_ids` took a new camera frame this control step; their frames are
    /// concatenated in `frames` (CHW uint8 each) and `ft_delayed` holds the F/T force that
    /// arrived with each (the sensor's delayed reading). Every other env advanced one
    /// control step without a frame.
    fn observe(
        &mut self,
        env_ids: &[usize],
        frames: &[u8],
        ft_delayed: &[[f64; 3]],
    ) -> Result<(), String>;
    /// The current estimate of `env`, N; `None` when it has none yet.
    fn estimate(&self, env: usize) -> Option<[f64; 3]>;
    /// Forgets `env`'s history (its episode was reset).
    fn reset_env(&mut self, env: usize) -> Result<(), String>;
}
