//! The built-in force controllers, as a class to drive an env from Python and as a whole
//! episode run in Rust (`rollout_controller`), for fast baselines.

use std::sync::Mutex;

use env_core::controllers::{ControllerKind, ForceController, VariableAdmittanceConfig};
use env_core::{ActionMode, Episode, Transition};
use numpy::ndarray::ArrayView2;
use numpy::ToPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::{parse_source, EnvConfig};
use crate::error::{config_error, guard_stateless, IntoPy, Kind};
use crate::info::{Columns, TRACE_FIELDS};

pub const CONTROLLER_NAMES: [&str; 3] = ["pid-va", "admittance", "force-pi"];

fn parse_kind(name: &str) -> PyResult<ControllerKind> {
    ControllerKind::parse(name).ok_or_else(|| {
        config_error("controller", format!("`{name}` is not one of {CONTROLLER_NAMES:?}"))
    })
}

fn parse_va(va_config_json: Option<&str>) -> PyResult<VariableAdmittanceConfig> {
    match va_config_json {
        None => Ok(VariableAdmittanceConfig::default()),
        Some(text) => {
            let cfg: VariableAdmittanceConfig =
                serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(text))
                    .map_err(|e| {
                        let path = e.path().to_string();
                        config_error(
                            &format!(
                                "task.controller{}",
                                if path == "." { String::new() } else { format!(".{path}") }
                            ),
                            e.into_inner().to_string(),
                        )
                    })?;
            cfg.validate().py_err()?;
            Ok(cfg)
        }
    }
}

/// A force controller on the normal axis: force reading in, normal velocity command out
/// (m/s, positive lifts the sensor).
///
/// `name` is one of "pid-va" (the paper's PID variable admittance, Eq. 25-26), "admittance"
/// (fixed gain) or "force-pi". `va_config_json` sets the PID-VA gains (the `task.controller`
/// section of an env config); the other laws have fixed gains.
#[pyclass(module = "tactile_gym._core", name = "Controller")]
pub struct Controller {
    name: String,
    law: Mutex<Box<dyn ForceController>>,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller").field("name", &self.name).finish_non_exhaustive()
    }
}

#[pymethods]
impl Controller {
    #[new]
    #[pyo3(signature = (name, va_config_json = None))]
    fn new(name: &str, va_config_json: Option<&str>) -> PyResult<Self> {
        guard_stateless(|| {
            let kind = parse_kind(name)?;
            let law = kind.build(&parse_va(va_config_json)?).py_err()?;
            Ok(Self { name: name.to_owned(), law: Mutex::new(law) })
        })
    }

    /// Clears the controller's memory (integral, derivative filter).
    fn reset(&self) -> PyResult<()> {
        guard_stateless(|| {
            self.law.lock().map_err(|_| Kind::State.err("controller lock poisoned"))?.reset();
            Ok(())
        })
    }

    /// One control tick: the normal velocity command for the observed normal force.
    fn command(&self, force_n: f64, desired_n: f64, dt: f64) -> PyResult<f64> {
        if !(force_n.is_finite() && desired_n.is_finite() && dt.is_finite() && dt > 0.0) {
            return Err(Kind::Action.err(format!(
                "command({force_n}, {desired_n}, {dt}): inputs must be finite and dt > 0"
            )));
        }
        guard_stateless(|| {
            Ok(self
                .law
                .lock()
                .map_err(|_| Kind::State.err("controller lock poisoned"))?
                .command(force_n, desired_n, dt))
        })
    }

    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// The built-in controllers' names.
    #[staticmethod]
    fn names() -> Vec<&'static str> {
        CONTROLLER_NAMES.to_vec()
    }

    fn __repr__(&self) -> String {
        format!("Controller({:?})", self.name)
    }
}

/// Runs one episode of a built-in controller entirely in Rust, in velocity action mode: each
/// step the controller reads the observed normal force (of `force_source`: "oracle" the true
/// force, "ft" the delayed, noisy F/T sensor) and its command becomes the action
/// `clip(command / task.max_action_velocity_m_s, -1, 1)`. The same loop through `Env` from
/// Python gives the same numbers, bit for bit.
///
/// Returns a dict of arrays with one row per sample (row 0 is the reset state): `time_s`,
/// `force_true` (T, 3), `force_measured` (T, 3, the F/T reading), `force_estimate` (T, 3, what
/// the controller saw), `position_m` (T, 3), `in_nut_region`, `progress`, `command_m_s`,
/// `reward`; plus `nut_regions` (K, 2, in progress units), `terminated`, `truncated`, `steps`.
#[pyfunction]
#[pyo3(signature = (config_json, controller, seed = 0, force_source = "oracle", max_steps = None))]
pub fn rollout_controller<'py>(
    py: Python<'py>,
    config_json: Option<&str>,
    controller: &str,
    seed: u64,
    force_source: &str,
    max_steps: Option<u64>,
) -> PyResult<Bound<'py, PyDict>> {
    guard_stateless(|| {
        let cfg = EnvConfig::from_json_or_default(config_json)?;
        let source = parse_source(force_source).py_err()?;
        if source == env_core::ForceSource::External {
            return Err(config_error("force_source", "rollout_controller needs \"oracle\" or \"ft\": an external estimate comes from Python"));
        }
        let kind = parse_kind(controller)?;
        let mut law = kind.build(&cfg.task.controller).py_err()?;
        let mut ep =
            Episode::new(cfg.scene.clone(), cfg.task.clone(), source, ActionMode::Velocity)
                .py_err()?;
        let (fd, vmax, dt) = (
            cfg.task.desired_force_n,
            cfg.task.max_action_velocity_m_s,
            cfg.scene.rates.control_dt(),
        );
        let limit = max_steps.unwrap_or(u64::MAX);
        let (trace, last, steps) = py
            .detach(|| -> env_core::error::Result<(Columns, Transition, u64)> {
                let mut trace = Columns::empty(&TRACE_FIELDS);
                law.reset();
                let mut t = ep.reset(seed)?;
                trace.push(&t);
                let mut steps = 0;
                while steps < limit && !(t.terminated || t.truncated) {
                    let command = law.command(t.force_estimate[2], fd, dt);
                    t = ep.step((command / vmax).clamp(-1.0, 1.0))?;
                    trace.push(&t);
                    steps += 1;
                }
                Ok((trace, t, steps))
            })
            .py_err()?;
        let d = PyDict::new(py);
        trace.insert_into(py, &d)?;
        let regions: Vec<f64> =
            ep.scene().nut_regions().into_iter().flat_map(|(a, b)| [a, b]).collect();
        let regions = ArrayView2::from_shape((regions.len() / 2, 2), &regions)
            .map_err(|e| crate::error::TactileGymError::new_err(format!("internal error: {e}")))?
            .to_pyarray(py);
        d.set_item("nut_regions", regions)?;
        d.set_item("terminated", last.terminated)?;
        d.set_item("truncated", last.truncated)?;
        d.set_item("steps", steps)?;
        Ok(d)
    })
}

/// Raises a Rust panic inside the bindings' panic guard; for tests of that guard only.
#[pyfunction]
pub fn _test_panic(message: &str) -> PyResult<()> {
    guard_stateless(|| -> PyResult<()> { panic!("{message}") })
}
