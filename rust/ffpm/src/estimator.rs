//! Batched force estimation for N envs: push the frames of the envs whose camera ticked and
//! run all their stacks through the full model in one session call.

use std::path::Path;

use crate::contract::{LoadedModel, ModelOptions};
use crate::error::{FfpmError, Result};
use crate::frame_stack::FrameStack;
use crate::model::FfpmModel;

/// What the env side needs from an FFPM estimator, full-stack or streaming.
pub trait ForceEstimator {
    /// N, the number of envs.
    fn num_envs(&self) -> usize;
    /// Bytes in one CHW uint8 camera frame, 3 · H · W.
    fn frame_len(&self) -> usize;
    /// Takes the newest frame of each env in `env_ids` (distinct, each `< N`), concatenated in
    /// that order in `frames`, and updates those envs' estimates with one batched model call.
    /// Input is checked before anything changes. An inference error leaves the frames pushed
    /// and the estimates as they were; reset the envs of that call before going on.
    fn on_frames(&mut self, env_ids: &[usize], frames: &[u8]) -> Result<()>;
    /// The latest force estimate of `env` in newtons: the model's output for the newest frame
    /// (last time step). `None` before the first frame after a reset, or if `env >= N`.
    fn estimate(&self, env: usize) -> Option<[f64; 3]>;
    /// Forgets `env`'s frames and estimate, e.g. when its episode resets.
    fn reset_env(&mut self, env: usize) -> Result<()>;
}

/// Checks one tick's arguments: ids in range and distinct, one frame per id.
#[derive(Debug, Clone)]
pub(crate) struct TickCheck {
    seen: Vec<u64>,
    tick: u64,
}

impl TickCheck {
    pub fn new(n_envs: usize) -> Self {
        Self { seen: vec![0; n_envs], tick: 0 }
    }

    pub fn check(&mut self, env_ids: &[usize], frames: &[u8], frame_len: usize) -> Result<()> {
        if frames.len() != env_ids.len() * frame_len {
            return Err(FfpmError::shape(
                format!(
                    "{} frames of {frame_len} bytes ({} bytes)",
                    env_ids.len(),
                    env_ids.len() * frame_len
                ),
                format!("{} bytes", frames.len()),
            ));
        }
        self.tick += 1;
        for &env in env_ids {
            match self.seen.get_mut(env) {
                None => {
                    return Err(FfpmError::shape(
                        format!("env ids < {}", self.seen.len()),
                        format!("env id {env}"),
                    ))
                }
                Some(s) if *s == self.tick => {
                    return Err(FfpmError::shape(
                        "distinct env ids in one call",
                        format!("env id {env} twice"),
                    ))
                }
                Some(s) => *s = self.tick,
            }
        }
        Ok(())
    }
}

pub(crate) fn check_env(env: usize, n_envs: usize) -> Result<()> {
    if env < n_envs {
        Ok(())
    } else {
        Err(FfpmError::shape(format!("env id < {n_envs}"), format!("env id {env}")))
    }
}

/// Takes as each env's estimate the force of the last of its `t` time steps in `output`
/// (the model's `force_n`, [batch, t, 3] with one batch row per id in `env_ids`).
pub(crate) fn keep_last_steps(
    estimates: &mut [Option<[f32; 3]>],
    env_ids: &[usize],
    output: &[f32],
    t: usize,
) {
    for (j, &env) in env_ids.iter().enumerate() {
        let last = (j * t + t - 1) * 3;
        estimates[env] = Some([output[last], output[last + 1], output[last + 2]]);
    }
}

pub(crate) fn to_f64(f: [f32; 3]) -> [f64; 3] {
    f.map(f64::from)
}

/// N frame stacks and one full-stack session.
#[derive(Debug)]
pub struct BatchEstimator {
    model: FfpmModel,
    stacks: Vec<FrameStack>,
    estimates: Vec<Option<[f32; 3]>>,
    check: TickCheck,
    /// Reused model input and output for up to N envs.
    input: Vec<u8>,
    output: Vec<f32>,
}

impl BatchEstimator {
    /// Wraps a loaded model for `n_envs` envs.
    pub fn new(model: FfpmModel, n_envs: usize) -> Result<Self> {
        if n_envs == 0 {
            return Err(FfpmError::config("n_envs", "needs at least 1 env"));
        }
        if n_envs > 1 && model.batch_of_one() {
            return Err(FfpmError::config(
                "n_envs",
                format!(
                    "{n_envs} envs need a batched session; this model was loaded with batch_of_one"
                ),
            ));
        }
        let (t, frame_len) = (model.frames(), model.frame_len());
        let stacks =
            (0..n_envs).map(|_| FrameStack::new(t, frame_len)).collect::<Result<Vec<_>>>()?;
        Ok(Self {
            stacks,
            estimates: vec![None; n_envs],
            check: TickCheck::new(n_envs),
            input: vec![0; n_envs * t * frame_len],
            output: vec![0.0; n_envs * t * 3],
            model,
        })
    }

    /// Loads the full model at `path` (see [`FfpmModel::load`]) for `n_envs` envs.
    pub fn load(path: impl AsRef<Path>, n_envs: usize, opts: &ModelOptions) -> Result<Self> {
        if n_envs == 0 {
            return Err(FfpmError::config("n_envs", "needs at least 1 env"));
        }
        Self::new(FfpmModel::load(path, &opts.for_envs(n_envs))?, n_envs)
    }

    pub fn model(&self) -> &FfpmModel {
        &self.model
    }

    /// The frame stack of `env`, if it exists.
    pub fn frame_stack(&self, env: usize) -> Option<&FrameStack> {
        self.stacks.get(env)
    }
}

impl ForceEstimator for BatchEstimator {
    fn num_envs(&self) -> usize {
        self.stacks.len()
    }

    fn frame_len(&self) -> usize {
        self.model.frame_len()
    }

    fn on_frames(&mut self, env_ids: &[usize], frames: &[u8]) -> Result<()> {
        let frame_len = self.model.frame_len();
        self.check.check(env_ids, frames, frame_len)?;
        if env_ids.is_empty() {
            return Ok(());
        }
        let t = self.model.frames();
        let stack_len = t * frame_len;
        for (j, (&env, frame)) in env_ids.iter().zip(frames.chunks_exact(frame_len)).enumerate() {
            let stack = &mut self.stacks[env];
            stack.push(frame)?;
            stack.stack_into(&mut self.input[j * stack_len..(j + 1) * stack_len])?;
        }
        let n = env_ids.len();
        self.model.run_into(&self.input[..n * stack_len], n, &mut self.output[..n * t * 3])?;
        keep_last_steps(&mut self.estimates, env_ids, &self.output, t);
        Ok(())
    }

    fn estimate(&self, env: usize) -> Option<[f64; 3]> {
        self.estimates.get(env).copied().flatten().map(to_f64)
    }

    fn reset_env(&mut self, env: usize) -> Result<()> {
        check_env(env, self.stacks.len())?;
        self.stacks[env].reset();
        self.estimates[env] = None;
        Ok(())
    }
}
