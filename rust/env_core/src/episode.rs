//! The force-tracking task on top of a scene: actions, the observation vector, reward terms,
//! termination and truncation. Everything an env step needs happens in one Rust call.

use serde::{Deserialize, Serialize};

use crate::config::{check_range, SceneConfig};
use crate::controllers::{ForceController, VariableAdmittance, VariableAdmittanceConfig};
use crate::error::{ConfigError, EnvError, Result};
use crate::estimate::ExternalEstimator;
use crate::scene::{Scene, StepOutput};

/// Where the force the agent (and the residual base law) sees comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceSource {
    /// The true contact force (an oracle no real bench has).
    Oracle,
    /// The F/T sensor: delayed, low-passed, noisy.
    Ft,
    /// Supplied by the caller each step (a learned estimator such as FFPM + EWRC).
    External,
}

/// How an action in [−1, 1] becomes a normal velocity command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// v = a · max_action_velocity_m_s.
    Velocity,
    /// v = PID variable admittance(observed force) + a · residual_velocity_m_s.
    Residual,
}

/// The task's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskConfig {
    pub desired_force_n: f64,
    /// Normal velocity for |a| = 1 in velocity mode, m/s.
    pub max_action_velocity_m_s: f64,
    /// Normal velocity for |a| = 1 in residual mode, m/s.
    pub residual_velocity_m_s: f64,
    /// True normal force above which the episode terminates, N.
    pub safety_force_n: f64,
    /// Normal force below which the sensor counts as out of contact, N.
    pub contact_threshold_n: f64,
    /// Time out of contact after which the episode terminates, s.
    pub max_contact_loss_s: f64,
    /// Reward per step while out of contact (subtracted).
    pub contact_loss_penalty: f64,
    /// Reward on a safety breach (subtracted once).
    pub safety_penalty: f64,
    /// Reward per control step of the track an early-ended (terminated) episode leaves undone,
    /// subtracted once on the terminating step: with the default (the tracking and contact-loss
    /// terms of a step out of contact), ending an episode early never pays more than riding
    /// out the rest of the track, since every per-step reward is negative.
    pub unfinished_step_penalty: f64,
    /// The episode starts pressed to this force (relaxed), N.
    pub initial_force_n: f64,
    /// The base law of the residual action mode (and of the `pid-va` controller).
    pub controller: VariableAdmittanceConfig,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            desired_force_n: 2.0,
            max_action_velocity_m_s: 0.1,
            residual_velocity_m_s: 0.02,
            safety_force_n: 25.0,
            contact_threshold_n: 0.05,
            max_contact_loss_s: 0.5,
            contact_loss_penalty: 1.0,
            safety_penalty: 50.0,
            unfinished_step_penalty: 2.0,
            initial_force_n: 2.0,
            controller: VariableAdmittanceConfig::default(),
        }
    }
}

impl TaskConfig {
    pub fn validate(&self) -> std::result::Result<(), ConfigError> {
        check_range("task.desired_force_n", self.desired_force_n, 0.1, 10.0)?;
        check_range("task.max_action_velocity_m_s", self.max_action_velocity_m_s, 1.0e-4, 1.0)?;
        check_range("task.residual_velocity_m_s", self.residual_velocity_m_s, 0.0, 1.0)?;
        check_range("task.safety_force_n", self.safety_force_n, self.desired_force_n, 100.0)?;
        check_range(
            "task.contact_threshold_n",
            self.contact_threshold_n,
            0.0,
            self.desired_force_n,
        )?;
        check_range("task.max_contact_loss_s", self.max_contact_loss_s, 0.0, 100.0)?;
        check_range("task.contact_loss_penalty", self.contact_loss_penalty, 0.0, 1.0e3)?;
        check_range("task.safety_penalty", self.safety_penalty, 0.0, 1.0e4)?;
        check_range("task.unfinished_step_penalty", self.unfinished_step_penalty, 0.0, 1.0e3)?;
        check_range("task.initial_force_n", self.initial_force_n, 0.0, 20.0)?;
        self.controller
            .validate()
            .map_err(|e| ConfigError::new(format!("task.{}", e.field), e.message))
    }
}

/// Entries of the observation vector, in order (all SI).
pub const OBS_NAMES: [&str; 8] = [
    "force_x_n",
    "force_y_n",
    "force_z_n",
    "force_error_n",
    "normal_position_m",
    "normal_velocity_m_s",
    "progress",
    "previous_action",
];
pub const OBS_DIM: usize = OBS_NAMES.len();

/// The outcome of one env step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Transition {
    pub reward: f64,
    /// −|Fz − F_d| / F_d on the true force.
    pub reward_tracking: f64,
    pub reward_contact_loss: f64,
    pub reward_safety: f64,
    /// −`unfinished_step_penalty` × the control steps left on the track, on a terminating step.
    pub reward_unfinished: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub force_true: [f64; 3],
    pub force_estimate: [f64; 3],
    /// The normal velocity actually commanded, m/s.
    pub command_m_s: f64,
    pub scene: StepOutput,
}

/// A scene with the task around it.
#[derive(Debug)]
pub struct Episode {
    scene: Scene,
    task: TaskConfig,
    source: ForceSource,
    action_mode: ActionMode,
    base_law: VariableAdmittance,
    estimate: [f64; 3],
    external: [f64; 3],
    previous_action: f64,
    out_of_contact_s: f64,
    ended: bool,
    last: Transition,
}

impl Episode {
    pub fn new(
        scene_cfg: SceneConfig,
        task: TaskConfig,
        source: ForceSource,
        action_mode: ActionMode,
    ) -> Result<Self> {
        task.validate()?;
        let mut scene = Scene::new(scene_cfg)?;
        scene.set_render_camera(false);
        let base_law = VariableAdmittance::new(task.controller.clone())?;
        Ok(Self {
            scene,
            task,
            source,
            action_mode,
            base_law,
            estimate: [0.0; 3],
            external: [0.0; 3],
            previous_action: 0.0,
            out_of_contact_s: 0.0,
            ended: true,
            last: Transition::default(),
        })
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// Turns camera rendering on (image and learned-estimator modes need it).
    pub fn set_render_camera(&mut self, on: bool) {
        self.scene.set_render_camera(on);
    }

    pub fn task(&self) -> &TaskConfig {
        &self.task
    }

    pub fn source(&self) -> ForceSource {
        self.source
    }

    pub fn last(&self) -> &Transition {
        &self.last
    }

    /// The episode terminated or was truncated (or never started): `step` needs a `reset`.
    pub fn is_ended(&self) -> bool {
        self.ended
    }

    /// The force estimate the observation carries from now on, when the source is `External`
    /// (the last transition's `force_estimate` follows, so info and observation agree).
    pub fn set_external_estimate(&mut self, force_n: [f64; 3]) {
        self.external = force_n;
        if self.source == ForceSource::External {
            self.estimate = force_n;
            self.last.force_estimate = force_n;
        }
    }

    /// Feeds this env's new camera frame (if it took one) to `estimator` as env `index` and
    /// takes its estimate: the per-step hook of an `External` source, for an estimator that
    /// serves this env alone (a `VecEnv` batches with `update_estimates` instead).
    pub fn update_from(
        &mut self,
        index: usize,
        estimator: &mut dyn ExternalEstimator,
    ) -> Result<()> {
        let s = &self.last.scene;
        if s.camera_ticked {
            let ft = [s.wrench_measured[0], s.wrench_measured[1], s.wrench_measured[2]];
            estimator.observe(&[index], self.scene.image(), &[ft]).map_err(EnvError::Estimator)?;
        } else {
            // A control step without a frame still advances the estimator's prediction.
            estimator.observe(&[], &[], &[]).map_err(EnvError::Estimator)?;
        }
        if let Some(f) = estimator.estimate(index) {
            self.set_external_estimate(f);
        }
        Ok(())
    }

    pub fn reset(&mut self, seed: u64) -> Result<Transition> {
        let out = self.scene.reset(seed, self.task.initial_force_n)?;
        self.base_law.reset();
        self.previous_action = 0.0;
        self.out_of_contact_s = 0.0;
        self.ended = false;
        self.estimate = self.observed_force(&out);
        let f = &out.wrench_true;
        self.last = Transition {
            force_true: [f[0], f[1], f[2]],
            force_estimate: self.estimate,
            scene: out,
            ..Transition::default()
        };
        Ok(self.last)
    }

    fn observed_force(&self, out: &StepOutput) -> [f64; 3] {
        match self.source {
            ForceSource::Oracle => [out.wrench_true[0], out.wrench_true[1], out.wrench_true[2]],
            ForceSource::Ft => {
                [out.wrench_measured[0], out.wrench_measured[1], out.wrench_measured[2]]
            }
            ForceSource::External => self.external,
        }
    }

    /// Applies action `a` in [−1, 1] (clipped); a non-finite action is an error, nothing changes.
    pub fn step(&mut self, action: f64) -> Result<Transition> {
        if self.ended {
            return Err(EnvError::NeedsReset);
        }
        if !action.is_finite() {
            return Err(EnvError::InvalidAction(format!(
                "action is {action}; it must be a finite number in [-1, 1]"
            )));
        }
        let a = action.clamp(-1.0, 1.0);
        let dt = self.scene.config().rates.control_dt();
        let command = match self.action_mode {
            ActionMode::Velocity => a * self.task.max_action_velocity_m_s,
            ActionMode::Residual => {
                self.base_law.command(self.estimate[2], self.task.desired_force_n, dt)
                    + a * self.task.residual_velocity_m_s
            }
        };
        let out = self.scene.step(command)?;
        self.previous_action = a;
        self.estimate = self.observed_force(&out);
        let fz = out.wrench_true[2];
        let fd = self.task.desired_force_n;
        let reward_tracking = -(fz - fd).abs() / fd;
        let in_contact = fz >= self.task.contact_threshold_n;
        self.out_of_contact_s = if in_contact { 0.0 } else { self.out_of_contact_s + dt };
        let reward_contact_loss = if in_contact { 0.0 } else { -self.task.contact_loss_penalty };
        let breach = fz > self.task.safety_force_n;
        let reward_safety = if breach { -self.task.safety_penalty } else { 0.0 };
        let terminated = breach || self.out_of_contact_s > self.task.max_contact_loss_s;
        let truncated = !terminated && out.track_done;
        let reward_unfinished = if terminated {
            -self.task.unfinished_step_penalty * self.steps_left(out.time_s)
        } else {
            0.0
        };
        self.ended = terminated || truncated;
        let f = &out.wrench_true;
        self.last = Transition {
            reward: reward_tracking + reward_contact_loss + reward_safety + reward_unfinished,
            reward_tracking,
            reward_contact_loss,
            reward_safety,
            reward_unfinished,
            terminated,
            truncated,
            force_true: [f[0], f[1], f[2]],
            force_estimate: self.estimate,
            command_m_s: command,
            scene: out,
        };
        Ok(self.last)
    }

    /// Control steps from `time_s` to the end of the track.
    fn steps_left(&self, time_s: f64) -> f64 {
        let dt = self.scene.config().rates.control_dt();
        ((self.scene.trajectory().duration_s() - time_s) / dt).ceil().max(0.0)
    }

    /// Writes the observation vector (see `OBS_NAMES`) into `out`.
    pub fn observation(&self, out: &mut [f64]) -> Result<()> {
        if out.len() != OBS_DIM {
            return Err(EnvError::BufferShape {
                name: "observation",
                got: out.len(),
                expected: OBS_DIM,
            });
        }
        let s = &self.last.scene;
        let e = self.estimate;
        out.copy_from_slice(&[
            e[0],
            e[1],
            e[2],
            e[2] - self.task.desired_force_n,
            s.position_m[2],
            s.normal_velocity_m_s,
            s.progress,
            self.previous_action,
        ]);
        Ok(())
    }
}
