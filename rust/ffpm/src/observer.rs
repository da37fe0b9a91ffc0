//! The force observation of N envs: FFPM on each new camera frame, corrected by EWRC with the
//! delayed F/T readings, and predicted forward over the control ticks between frames.
//!
//! The caller (an env) hands in, per control step, the envs whose camera ticked with their new
//! frames and the F/T readings that arrived with them (already delayed by the sensor); it asks
//! for each env's estimate at every control step.

use serde::{Deserialize, Serialize};

use crate::error::{FfpmError, Result};
use crate::estimator::ForceEstimator;
use crate::ewrc::{ControlRateEwrc, EwrcConfig};

/// Which estimate the observer reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Correction {
    /// F_p of the newest frame, held between frames.
    Raw,
    /// EWRC: F_c at a frame (Eq. 14) and the P-step prediction between frames (Eq. 16–21).
    Ewrc,
}

/// FFPM + optional EWRC for N envs, batched across the envs whose camera ticked.
pub struct ForceObserver {
    estimator: Box<dyn ForceEstimator + Send>,
    ewrc: Vec<ControlRateEwrc>,
    correction: Correction,
}

impl std::fmt::Debug for ForceObserver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ForceObserver")
            .field("envs", &self.ewrc.len())
            .field("correction", &self.correction)
            .finish_non_exhaustive()
    }
}

impl ForceObserver {
    pub fn new(
        estimator: Box<dyn ForceEstimator + Send>,
        correction: Correction,
        ewrc: EwrcConfig,
    ) -> Result<Self> {
        let n = estimator.num_envs();
        let ewrc = (0..n).map(|_| ControlRateEwrc::new(ewrc)).collect::<Result<Vec<_>>>()?;
        Ok(Self { estimator, ewrc, correction })
    }

    pub fn num_envs(&self) -> usize {
        self.ewrc.len()
    }

    pub fn frame_len(&self) -> usize {
        self.estimator.frame_len()
    }

    pub fn correction(&self) -> Correction {
        self.correction
    }

    pub fn reset_env(&mut self, env: usize) -> Result<()> {
        let n = self.num_envs();
        let e = self
            .ewrc
            .get_mut(env)
            .ok_or_else(|| FfpmError::shape(format!("env index < {n}"), env.to_string()))?;
        e.reset();
        self.estimator.reset_env(env)
    }

    /// One control step. `env_ids`: the envs whose camera ticked, with their frames
    /// concatenated in `frames` and the F/T force that arrived at that frame in `ft_delayed`
    /// (`None`: no reading came). Every other env advances one tick of prediction.
    pub fn on_step(
        &mut self,
        env_ids: &[usize],
        frames: &[u8],
        ft_delayed: &[Option<[f64; 3]>],
    ) -> Result<()> {
        if ft_delayed.len() != env_ids.len() {
            return Err(FfpmError::shape(
                format!("{} F/T readings, one per env", env_ids.len()),
                ft_delayed.len().to_string(),
            ));
        }
        self.estimator.on_frames(env_ids, frames)?;
        self.ewrc.iter_mut().for_each(ControlRateEwrc::tick);
        for (&env, fr) in env_ids.iter().zip(ft_delayed) {
            let fp = self
                .estimator
                .estimate(env)
                .ok_or_else(|| FfpmError::shape("an estimate after a frame", "none"))?;
            self.ewrc[env].frame(fp, *fr)?;
        }
        Ok(())
    }

    /// The current estimate of `env`, N; `None` before its first frame.
    pub fn estimate(&self, env: usize) -> Option<[f64; 3]> {
        let fp = self.estimator.estimate(env)?;
        Some(match self.correction {
            Correction::Raw => fp,
            Correction::Ewrc => self.ewrc[env].estimate(),
        })
    }
}
