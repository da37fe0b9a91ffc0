//! N episodes stepped in parallel with rayon, writing into caller-provided rows.
//!
//! The thread pool is owned by the `VecEnv` and rebuilt when the process id changes: a pool's
//! worker threads do not survive `fork` (SB3's SubprocVecEnv forks), and using a dead pool
//! would hang the child.

use rayon::prelude::*;

use crate::config::SceneConfig;
use crate::episode::{ActionMode, Episode, ForceSource, TaskConfig, Transition, OBS_DIM};
use crate::error::{ConfigError, EnvError, Result};
use crate::estimate::ExternalEstimator;
use crate::memory;
use crate::scene::Scene;

/// The rows one vector step writes, one per env: observation (N × OBS_DIM, row-major), reward,
/// terminated, truncated. The rest of each env's transition is `VecEnv::envs()[i].last()`.
#[derive(Debug, Clone, Default)]
pub struct StepRows {
    pub obs: Vec<f64>,
    pub reward: Vec<f64>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
}

impl StepRows {
    /// Rows for `n` envs, zeroed.
    pub fn new(n: usize) -> Result<Self> {
        let what = "the step buffers";
        Ok(Self {
            obs: memory::filled(what, n * OBS_DIM, 0.0)?,
            reward: memory::filled(what, n, 0.0)?,
            terminated: memory::filled(what, n, false)?,
            truncated: memory::filled(what, n, false)?,
        })
    }

    /// Env `i`'s observation row.
    pub fn obs_row(&self, i: usize) -> &[f64] {
        &self.obs[i * OBS_DIM..(i + 1) * OBS_DIM]
    }

    /// Writes env `i`'s rows from its latest transition and observation.
    pub fn fill(&mut self, i: usize, env: &Episode) -> Result<()> {
        let t = env.last();
        env.observation(&mut self.obs[i * OBS_DIM..(i + 1) * OBS_DIM])?;
        self.reward[i] = t.reward;
        self.terminated[i] = t.terminated;
        self.truncated[i] = t.truncated;
        Ok(())
    }

    fn check(&self, n: usize) -> Result<()> {
        check_len("obs", self.obs.len(), n * OBS_DIM)?;
        check_len("reward", self.reward.len(), n)?;
        check_len("terminated", self.terminated.len(), n)?;
        check_len("truncated", self.truncated.len(), n)
    }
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

/// Most envs one `VecEnv` (or one FFPM estimator) serves: 4096 at the defaults need about
/// 1.5 GB.
pub const MAX_ENVS: usize = 4096;

/// Most worker threads a `VecEnv` may ask for: more than this only adds spawning time.
pub const MAX_THREADS: usize = 256;

/// `num_envs` in [1, MAX_ENVS], else a `ConfigError` naming it.
pub fn check_num_envs(n: usize) -> Result<()> {
    if (1..=MAX_ENVS).contains(&n) {
        Ok(())
    } else {
        Err(ConfigError::new("num_envs", format!("{n} is outside [1, {MAX_ENVS}]")).into())
    }
}

/// `threads` in [0, MAX_THREADS] (0: one per core), else a `ConfigError` naming it.
pub fn check_threads(threads: usize) -> Result<()> {
    if threads <= MAX_THREADS {
        Ok(())
    } else {
        Err(ConfigError::new(
            "threads",
            format!(
                "{threads} is above the maximum of {MAX_THREADS} worker threads (0: one per core)"
            ),
        )
        .into())
    }
}

fn check_len(name: &'static str, got: usize, expected: usize) -> Result<()> {
    if got == expected {
        Ok(())
    } else {
        Err(EnvError::BufferShape { name, got, expected })
    }
}

impl VecEnv {
    /// `n` envs in [1, `MAX_ENVS`]; `threads`: worker threads in [0, `MAX_THREADS`] (0: one per
    /// core). Memory the envs would need beyond what the system gives is an `OutOfMemory` error
    /// before anything is built.
    pub fn new(
        n: usize,
        scene: SceneConfig,
        task: TaskConfig,
        source: ForceSource,
        mode: ActionMode,
        threads: usize,
    ) -> Result<Self> {
        check_num_envs(n)?;
        check_threads(threads)?;
        let (shared, per_env) = Scene::estimated_bytes(&scene);
        memory::check_headroom(
            &format!("num_envs = {n} envs"),
            shared.saturating_add(per_env.saturating_mul(n)),
        )?;
        let mut envs = memory::empty(&format!("num_envs = {n} envs"), n)?;
        for _ in 0..n {
            envs.push(Episode::new(scene.clone(), task.clone(), source, mode)?);
        }
        let slots = memory::filled("the step buffers", n, StepSlot::default())?;
        Ok(Self { slots, envs, threads, pool: None })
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
    pub fn step(&mut self, actions: &[f64], rows: &mut StepRows) -> Result<()> {
        let n = self.envs.len();
        check_len("actions", actions.len(), n)?;
        rows.check(n)?;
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
            rows.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&slot.obs);
            rows.reward[i] = t.reward;
            rows.terminated[i] = t.terminated;
            rows.truncated[i] = t.truncated;
        }
        self.slots = slots;
        result
    }

    /// After a `step`: hands the new camera frames of all envs that took one to `estimator` in
    /// one batch, then gives every env its estimate (its last transition's `force_estimate`)
    /// and rewrites its observation row (the physics does not depend on it, so this order is
    /// exact).
    pub fn update_estimates(
        &mut self,
        estimator: &mut dyn ExternalEstimator,
        scratch: &mut EstimateScratch,
        obs: &mut [f64],
    ) -> Result<()> {
        let n = self.envs.len();
        check_len("obs", obs.len(), n * OBS_DIM)?;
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
        for (i, (env, row)) in self.envs.iter_mut().zip(obs.chunks_mut(OBS_DIM)).enumerate() {
            if let Some(f) = estimator.estimate(i) {
                env.set_external_estimate(f);
                env.observation(row)?;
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

    /// Bytes of every env's latest camera frame together (N × 3 × H × W).
    pub fn images_len(&self) -> usize {
        self.envs.first().map_or(0, |e| e.scene().image().len()) * self.envs.len()
    }

    /// Copies every env's latest camera frame into `out` (`images_len()` bytes).
    pub fn images(&self, out: &mut [u8]) -> Result<()> {
        let frame = self.envs.first().map_or(0, |e| e.scene().image().len());
        check_len("images", out.len(), frame * self.envs.len())?;
        for (env, chunk) in self.envs.iter().zip(out.chunks_mut(frame.max(1))) {
            chunk.copy_from_slice(env.scene().image());
        }
        Ok(())
    }
}
