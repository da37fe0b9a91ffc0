//! N episodes stepped in parallel with rayon, writing into caller-provided buffers.
//!
//! The thread pool is owned by the `VecEnv` and rebuilt when the process id changes: a pool's
//! worker threads do not survive `fork` (SB3's SubprocVecEnv forks), and using a dead pool
//! would hang the child.

use rayon::prelude::*;

use crate::config::SceneConfig;
use crate::episode::{ActionMode, Episode, ForceSource, TaskConfig, Transition, OBS_DIM};
use crate::error::{EnvError, Result};
use crate::estimate::ExternalEstimator;

/// Output buffers of one vector step, row-major per env. Lengths: obs N·OBS_DIM, forces N·3,
/// the rest N.
#[derive(Debug)]
pub struct StepBuffers<'a> {
    pub obs: &'a mut [f64],
    pub reward: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    pub force_true: &'a mut [f64],
    pub force_estimate: &'a mut [f64],
    pub progress: &'a mut [f64],
    pub camera_ticked: &'a mut [bool],
}

/// Buffers `update_estimates` reuses from step to step.
#[derive(Debug, Default)]
pub struct EstimateScratch {
    ids: Vec<usize>,
    frames: Vec<u8>,
    ft: Vec<[f64; 3]>,
}

/// One env's step result, before it is copied into the caller's buffers.
#[derive(Debug, Clone, Copy, Default)]
struct StepSlot {
    transition: Transition,
    obs: [f64; OBS_DIM],
}

#[derive(Debug)]
pub struct VecEnv {
    envs: Vec<Episode>,
    slots: Vec<StepSlot>,
    threads: usize,
    pool: Option<(u32, rayon::ThreadPool)>,
}

fn check_len(name: &'static str, got: usize, expected: usize) -> Result<()> {
    if got == expected {
        Ok(())
    } else {
        Err(EnvError::BufferShape { name, got, expected })
    }
}

impl VecEnv {
    /// `threads`: worker threads (0: one per core).
    pub fn new(
        n: usize,
        scene: SceneConfig,
        task: TaskConfig,
        source: ForceSource,
        mode: ActionMode,
        threads: usize,
    ) -> Result<Self> {
        if n == 0 || n > 4096 {
            return Err(crate::error::ConfigError::new(
                "num_envs",
                format!("{n} is outside [1, 4096]"),
            )
            .into());
        }
        let envs = (0..n)
            .map(|_| Episode::new(scene.clone(), task.clone(), source, mode))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self { slots: vec![StepSlot::default(); n], envs, threads, pool: None })
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn envs(&self) -> &[Episode] {
        &self.envs
    }

    pub fn envs_mut(&mut self) -> &mut [Episode] {
        &mut self.envs
    }

    fn pool(&mut self) -> Option<&rayon::ThreadPool> {
        let pid = std::process::id();
        if self.pool.as_ref().is_none_or(|(p, _)| *p != pid) {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(self.threads).build().ok();
            self.pool = pool.map(|p| (pid, p));
        }
        self.pool.as_ref().map(|(_, p)| p)
    }

    pub fn reset_one(&mut self, i: usize, seed: u64) -> Result<Transition> {
        let n = self.envs.len();
        self.envs
            .get_mut(i)
            .ok_or(EnvError::BufferShape { name: "env index", got: i, expected: n })?
            .reset(seed)
    }

    /// Steps every env with its action; an env whose action is not finite leaves all untouched.
    pub fn step(&mut self, actions: &[f64], buf: StepBuffers<'_>) -> Result<()> {
        let n = self.envs.len();
        check_len("actions", actions.len(), n)?;
        check_len("obs", buf.obs.len(), n * OBS_DIM)?;
        check_len("reward", buf.reward.len(), n)?;
        check_len("terminated", buf.terminated.len(), n)?;
        check_len("truncated", buf.truncated.len(), n)?;
        check_len("force_true", buf.force_true.len(), n * 3)?;
        check_len("force_estimate", buf.force_estimate.len(), n * 3)?;
        check_len("progress", buf.progress.len(), n)?;
        check_len("camera_ticked", buf.camera_ticked.len(), n)?;
        if let Some((i, a)) = actions.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(EnvError::InvalidAction(format!("action of env {i} is {a}")));
        }
        // Checked up front, so that an error leaves every env untouched.
        if self.envs.iter().any(Episode::is_ended) {
            return Err(EnvError::NeedsReset);
        }
        // Each env steps into its own slot (in parallel), then the slots are copied out.
        let step_one = |env: &mut Episode, a: f64, slot: &mut StepSlot| -> Result<()> {
            slot.transition = env.step(a)?;
            env.observation(&mut slot.obs)
        };
        let mut slots = std::mem::take(&mut self.slots);
        slots.resize(n, StepSlot::default());
        // Handing one env, or work for one thread, to a pool costs more than it saves;
        // without a pool of our own the steps run here, never on rayon's global pool (which
        // would not survive a fork either).
        let inline = n == 1 || self.threads == 1;
        let mut envs = std::mem::take(&mut self.envs);
        let result = match if inline { None } else { self.pool() } {
            Some(pool) => pool.install(|| {
                envs.par_iter_mut()
                    .zip(actions.par_iter())
                    .zip(slots.par_iter_mut())
                    .try_for_each(|((env, &a), slot)| step_one(env, a, slot))
            }),
            None => envs
                .iter_mut()
                .zip(actions)
                .zip(slots.iter_mut())
                .try_for_each(|((env, &a), slot)| step_one(env, a, slot)),
        };
        self.envs = envs;
        for (i, slot) in slots.iter().enumerate() {
            let t = &slot.transition;
            buf.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&slot.obs);
            buf.reward[i] = t.reward;
            buf.terminated[i] = t.terminated;
            buf.truncated[i] = t.truncated;
            buf.force_true[i * 3..i * 3 + 3].copy_from_slice(&t.force_true);
            buf.force_estimate[i * 3..i * 3 + 3].copy_from_slice(&t.force_estimate);
            buf.progress[i] = t.scene.progress;
            buf.camera_ticked[i] = t.scene.camera_ticked;
        }
        self.slots = slots;
        result
    }

    /// After a `step`: hands the new camera frames of all envs that took one to `estimator` in
    /// one batch, then gives every env its estimate and rewrites its rows of `obs` and
    /// `force_estimate` (the physics does not depend on it, so this order is exact).
    pub fn update_estimates(
        &mut self,
        estimator: &mut dyn ExternalEstimator,
        scratch: &mut EstimateScratch,
        obs: &mut [f64],
        force_estimate: &mut [f64],
    ) -> Result<()> {
        let n = self.envs.len();
        check_len("obs", obs.len(), n * OBS_DIM)?;
        check_len("force_estimate", force_estimate.len(), n * 3)?;
        scratch.ids.clear();
        scratch.frames.clear();
        scratch.ft.clear();
        for (i, env) in self.envs.iter().enumerate() {
            let s = &env.last().scene;
            if s.camera_ticked {
                scratch.ids.push(i);
                scratch.frames.extend_from_slice(env.scene().image());
                scratch.ft.push([s.wrench_measured[0], s.wrench_measured[1], s.wrench_measured[2]]);
            }
        }
        estimator
            .observe(&scratch.ids, &scratch.frames, &scratch.ft)
            .map_err(EnvError::Estimator)?;
        for (i, ((env, row), fe)) in self
            .envs
            .iter_mut()
            .zip(obs.chunks_mut(OBS_DIM))
            .zip(force_estimate.chunks_mut(3))
            .enumerate()
        {
            if let Some(f) = estimator.estimate(i) {
                env.set_external_estimate(f);
                env.observation(row)?;
                fe.copy_from_slice(&f);
            }
        }
        Ok(())
    }

    /// Resets env `i` and starts `estimator` on its reset frame.
    pub fn reset_one_with(
        &mut self,
        i: usize,
        seed: u64,
        estimator: &mut dyn ExternalEstimator,
    ) -> Result<Transition> {
        self.reset_one(i, seed)?;
        estimator.reset_env(i).map_err(EnvError::Estimator)?;
        let env = &mut self.envs[i];
        env.update_from(i, estimator)?;
        Ok(*env.last())
    }

    /// Copies every env's latest camera frame into `out` (N × 3 × H × W).
    pub fn images(&self, out: &mut [u8]) -> Result<()> {
        let frame = self.envs.first().map_or(0, |e| e.scene().image().len());
        check_len("images", out.len(), frame * self.envs.len())?;
        for (env, chunk) in self.envs.iter().zip(out.chunks_mut(frame.max(1))) {
            chunk.copy_from_slice(env.scene().image());
        }
        Ok(())
    }
}
