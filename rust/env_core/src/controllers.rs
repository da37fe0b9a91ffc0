//! Force controllers on the normal axis: the paper's PID variable-admittance law (Eq. 25–26), a
//! fixed-gain admittance law and a force PI loop.
//!
//! Sign conventions: ΔF = F_ext − F_d, with F_ext the normal contact force (positive when the
//! sensor presses on the plate); the output is a normal velocity, positive lifting the sensor.
//! Too much force (ΔF > 0) therefore lifts.
//!
//! Eq. 26 as printed adds F_d(t)/B to the velocity, which makes the end-effector move at F_d/B
//! even when ΔF = 0. From Eq. 23–25 with x_d constant, B·ė = ΔF − K_v·e and
//! K_v·e = −(k_p ΔF + k_i ∫ΔF + k_d ΔḞ), so ẋ = [(k_p + 1) ΔF + k_i ∫ΔF + k_d ΔḞ] / B: the
//! consistent form, without the F_d term. It is the default; `printed_eq26` restores the F_d/B
//! term (a test shows which one holds 2 N on the flat plate).

use serde::{Deserialize, Serialize};

use crate::config::check_range;
use crate::error::ConfigError;

/// A law that turns a force reading into a normal velocity command each control tick.
pub trait ForceController: Send {
    fn reset(&mut self);
    /// `force_n`: the observed normal force; returns the normal velocity command, m/s.
    fn command(&mut self, force_n: f64, desired_n: f64, dt: f64) -> f64;
}

/// Gains of the PID variable-admittance law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VariableAdmittanceConfig {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// Damping B of the admittance, N·s/m.
    pub damping_n_s_m: f64,
    /// Cut-off of the low-pass on dΔF/dt (the raw difference of a noisy signal is unusable), Hz.
    pub derivative_cutoff_hz: f64,
    /// Bound on |k_i ∫ΔF| (anti-windup), N.
    pub integral_limit_n: f64,
    /// Eq. 26 exactly as printed, with its +F_d/B term.
    pub printed_eq26: bool,
}

impl Default for VariableAdmittanceConfig {
    fn default() -> Self {
        Self {
            kp: 0.2,
            ki: 0.5,
            kd: 0.01,
            damping_n_s_m: 150.0,
            derivative_cutoff_hz: 15.0,
            integral_limit_n: 1.0,
            printed_eq26: false,
        }
    }
}

impl VariableAdmittanceConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_range("controller.kp", self.kp, -0.99, 100.0)?;
        check_range("controller.ki", self.ki, 0.0, 1.0e3)?;
        check_range("controller.kd", self.kd, 0.0, 10.0)?;
        check_range("controller.damping_n_s_m", self.damping_n_s_m, 1.0, 1.0e5)?;
        check_range("controller.derivative_cutoff_hz", self.derivative_cutoff_hz, 0.1, 1.0e3)?;
        check_range("controller.integral_limit_n", self.integral_limit_n, 0.0, 100.0)?;
        Ok(())
    }
}

/// Eq. 26: ẋ = [(k_p + 1) ΔF + k_i Δt Σ ΔF + k_d dΔF/dt (+ F_d if printed)] / B.
#[derive(Debug, Clone)]
pub struct VariableAdmittance {
    cfg: VariableAdmittanceConfig,
    integral: f64,
    previous_error: Option<f64>,
    derivative: f64,
}

impl VariableAdmittance {
    pub fn new(cfg: VariableAdmittanceConfig) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self { cfg, integral: 0.0, previous_error: None, derivative: 0.0 })
    }
}

impl ForceController for VariableAdmittance {
    fn reset(&mut self) {
        self.integral = 0.0;
        self.previous_error = None;
        self.derivative = 0.0;
    }

    fn command(&mut self, force_n: f64, desired_n: f64, dt: f64) -> f64 {
        let c = &self.cfg;
        let error = force_n - desired_n;
        let raw_rate = self.previous_error.map_or(0.0, |p| (error - p) / dt);
        let blend = 1.0 - (-2.0 * std::f64::consts::PI * c.derivative_cutoff_hz * dt).exp();
        self.derivative += blend * (raw_rate - self.derivative);
        self.previous_error = Some(error);
        self.integral += error * dt;
        if c.ki > 0.0 {
            let bound = c.integral_limit_n / c.ki;
            self.integral = self.integral.clamp(-bound, bound);
        }
        let mut drive = (c.kp + 1.0) * error + c.ki * self.integral + c.kd * self.derivative;
        if c.printed_eq26 {
            drive += desired_n;
        }
        drive / c.damping_n_s_m
    }
}

/// Fixed-gain admittance: ẋ = ΔF / B (Eq. 23 with K = 0 and no force feed-forward).
#[derive(Debug, Clone)]
pub struct Admittance {
    pub damping_n_s_m: f64,
}

impl Default for Admittance {
    fn default() -> Self {
        Self { damping_n_s_m: 170.0 }
    }
}

impl ForceController for Admittance {
    fn reset(&mut self) {}
    fn command(&mut self, force_n: f64, desired_n: f64, _dt: f64) -> f64 {
        (force_n - desired_n) / self.damping_n_s_m
    }
}

/// A force PI loop: ẋ = k_p ΔF + k_i ∫ΔF.
#[derive(Debug, Clone)]
pub struct ForcePi {
    pub kp_m_s_n: f64,
    pub ki_m_s2_n: f64,
    integral: f64,
}

impl Default for ForcePi {
    fn default() -> Self {
        Self { kp_m_s_n: 0.004, ki_m_s2_n: 0.02, integral: 0.0 }
    }
}

impl ForceController for ForcePi {
    fn reset(&mut self) {
        self.integral = 0.0;
    }
    fn command(&mut self, force_n: f64, desired_n: f64, dt: f64) -> f64 {
        let e = force_n - desired_n;
        self.integral = (self.integral + e * dt).clamp(-5.0, 5.0);
        self.kp_m_s_n * e + self.ki_m_s2_n * self.integral
    }
}

/// The built-in laws by name, as the CLI spells them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    PidVa,
    Admittance,
    ForcePi,
}

impl ControllerKind {
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "pid-va" => Some(Self::PidVa),
            "admittance" => Some(Self::Admittance),
            "force-pi" => Some(Self::ForcePi),
            _ => None,
        }
    }

    pub fn build(
        self,
        va: &VariableAdmittanceConfig,
    ) -> Result<Box<dyn ForceController>, ConfigError> {
        Ok(match self {
            Self::PidVa => Box::new(VariableAdmittance::new(va.clone())?),
            Self::Admittance => Box::new(Admittance::default()),
            Self::ForcePi => Box::new(ForcePi::default()),
        })
    }
}
