//! `Env`: one `env_core::Episode` behind a Python class.

use std::sync::{Mutex, MutexGuard};

use env_core::{ActionMode, Episode, ExternalEstimator, ForceSource, Transition, OBS_DIM};
use numpy::ndarray::ArrayView3;
use numpy::{PyArray1, PyArray3, ToPyArray};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::config::{mode_name, parse_mode, parse_source, source_name, EnvConfig};
use crate::error::{guard, guard_stateless, lock_state, IntoPy, Kind};
use crate::ffpm_estimator::FfpmEstimator;
use crate::info::transition_info;

/// What every env class is built from: the config and the two mode spellings, parsed.
#[derive(Debug, Clone)]
pub struct EnvSpec {
    pub config: EnvConfig,
    pub source: ForceSource,
    pub mode: ActionMode,
}

impl EnvSpec {
    /// Parses a JSON config (missing keys: the paper's defaults, `None`: all defaults) and the
    /// force source and action mode names.
    pub fn parse(
        config_json: Option<&str>,
        force_source: &str,
        action_mode: &str,
    ) -> PyResult<Self> {
        Ok(Self {
            config: EnvConfig::from_json_or_default(config_json)?,
            source: parse_source(force_source).py_err()?,
            mode: parse_mode(action_mode).py_err()?,
        })
    }

    /// A fresh episode of this spec, or of `config` in its place.
    pub fn episode(&self, config: Option<&EnvConfig>) -> PyResult<Episode> {
        let c = config.unwrap_or(&self.config);
        Episode::new(c.scene.clone(), c.task.clone(), self.source, self.mode).py_err()
    }

    /// Shape of a camera frame, (3, H, W).
    pub fn image_shape(&self) -> (usize, usize, usize) {
        let cam = &self.config.scene.camera;
        (3, cam.height_px as usize, cam.width_px as usize)
    }

    /// An estimator can feed envs of this spec only through the "external" force source.
    pub fn check_estimator(&self, estimator: &FfpmEstimator, num_envs: usize) -> PyResult<()> {
        if self.source != ForceSource::External {
            return Err(crate::error::config_error(
                "force_source",
                "an estimator needs force_source=\"external\"",
            ));
        }
        let (c, h, w) = self.image_shape();
        estimator.check_fits(num_envs, c * h * w)
    }

    pub fn repr_fields(&self) -> String {
        format!(
            "force_source={:?}, action_mode={:?}",
            source_name(self.source),
            mode_name(self.mode)
        )
    }
}

pub fn observation_array<'py>(
    py: Python<'py>,
    ep: &Episode,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let mut obs = [0.0; OBS_DIM];
    ep.observation(&mut obs).py_err()?;
    Ok(PyArray1::from_slice(py, &obs))
}

pub fn image_array<'py>(py: Python<'py>, ep: &Episode) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let cam = &ep.scene().config().camera;
    let shape = (3, cam.height_px as usize, cam.width_px as usize);
    let view = ArrayView3::from_shape(shape, ep.scene().image()).map_err(|e| {
        crate::error::TactileGymError::new_err(format!("internal error: image buffer: {e}"))
    })?;
    Ok(view.to_pyarray(py))
}

/// What an `Env` changes as it runs, behind its lock.
#[derive(Debug)]
struct EnvState {
    episode: Episode,
    /// The Rust FFPM estimator feeding the "external" force source, if attached.
    estimator: Option<Py<FfpmEstimator>>,
    render_camera: bool,
    poisoned: bool,
}

/// One simulated episode of the sliding force-tracking task.
///
/// `config_json` is one JSON object: the scene's sections (`plate`, `nuts`, `trajectory`,
/// `tactip`, `robot`, `ft`, `camera`, `rates`) and `task`; missing keys take the paper's
/// defaults, unknown keys raise `ConfigError`. The env must be reset before it is stepped.
/// An env is not thread-safe: a call from a second thread while one runs raises `StateError`.
#[pyclass(module = "tactile_gym._core", name = "Env", frozen)]
#[derive(Debug)]
pub struct Env {
    spec: EnvSpec,
    track_duration_s: f64,
    state: Mutex<EnvState>,
}

impl Env {
    fn state(&self) -> PyResult<MutexGuard<'_, EnvState>> {
        lock_state(&self.state, "Env")
    }

    /// Runs `advance` (a reset or a step) with the GIL released, then, with an estimator
    /// attached, hands it this step's frame and takes its estimate. Returns the transition and
    /// the observation after it.
    fn advance<'py>(
        &self,
        py: Python<'py>,
        reset: bool,
        advance: impl FnOnce(&mut Episode) -> env_core::error::Result<Transition> + Send,
    ) -> PyResult<(Transition, Bound<'py, PyArray1<f64>>)> {
        let mut st = self.state()?;
        let EnvState { episode, estimator, poisoned, .. } = &mut *st;
        let est = estimator.as_ref().map(|e| e.get());
        guard(poisoned, || {
            // Detached, so that envs in other Python threads step at the same time.
            let t = py
                .detach(|| -> env_core::error::Result<Transition> {
                    let t = advance(episode)?;
                    let Some(est) = est else {
                        return Ok(t);
                    };
                    est.with(|o| {
                        if reset {
                            o.reset_env(0).map_err(env_core::EnvError::Estimator)?;
                        }
                        episode.update_from(0, o)?;
                        Ok(*episode.last())
                    })
                })
                .py_err()?;
            Ok((t, observation_array(py, episode)?))
        })
    }
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (config_json = None, force_source = "oracle", action_mode = "velocity"))]
    fn new(config_json: Option<&str>, force_source: &str, action_mode: &str) -> PyResult<Self> {
        guard_stateless(|| {
            let spec = EnvSpec::parse(config_json, force_source, action_mode)?;
            let episode = spec.episode(None)?;
            Ok(Self {
                track_duration_s: episode.scene().trajectory().duration_s(),
                spec,
                state: Mutex::new(EnvState {
                    episode,
                    estimator: None,
                    render_camera: false,
                    poisoned: false,
                }),
            })
        })
    }

    /// Starts an episode; returns `(observation, info)`.
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let (t, obs) = self.advance(py, true, |ep| ep.reset(seed))?;
        Ok((obs, transition_info(py, &t)?))
    }

    /// Feeds the "external" force source from a Rust `FfpmEstimator` (for one env): from the
    /// next reset on, every camera frame goes through FFPM (and EWRC) inside `step`.
    fn attach_estimator(&self, estimator: Py<FfpmEstimator>) -> PyResult<()> {
        self.spec.check_estimator(estimator.get(), 1)?;
        self.set_render_camera(true)?;
        self.state()?.estimator = Some(estimator);
        Ok(())
    }

    /// Applies `action` in [-1, 1] (clipped); returns `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: f64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, bool, Bound<'py, PyDict>)> {
        let (t, obs) = self.advance(py, false, |ep| ep.step(action))?;
        Ok((obs, t.reward, t.terminated, t.truncated, transition_info(py, &t)?))
    }

    /// The current observation (after `set_external_estimate`, it carries the new estimate).
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut st = self.state()?;
        let EnvState { episode, poisoned, .. } = &mut *st;
        guard(poisoned, || observation_array(py, episode))
    }

    /// The latest camera frame, a uint8 copy of shape (3, H, W). Frames are only rendered while
    /// `set_render_camera(True)`.
    fn image<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let mut st = self.state()?;
        let EnvState { episode, poisoned, .. } = &mut *st;
        guard(poisoned, || image_array(py, episode))
    }

    /// Turns the camera renderer on or off (it never changes the physics).
    fn set_render_camera(&self, on: bool) -> PyResult<()> {
        let mut st = self.state()?;
        let EnvState { episode, poisoned, render_camera, .. } = &mut *st;
        guard(poisoned, || {
            episode.set_render_camera(on);
            *render_camera = on;
            Ok(())
        })
    }

    #[getter]
    fn render_camera(&self) -> PyResult<bool> {
        Ok(self.state()?.render_camera)
    }

    /// Sets the force estimate `[fx, fy, fz]` (N) that the observation carries when the force
    /// source is "external".
    fn set_external_estimate(&self, force_n: [f64; 3]) -> PyResult<()> {
        if force_n.iter().any(|f| !f.is_finite()) {
            return Err(
                Kind::Action.err(format!("external force estimate {force_n:?} is not finite"))
            );
        }
        let mut st = self.state()?;
        let EnvState { episode, poisoned, .. } = &mut *st;
        guard(poisoned, || {
            episode.set_external_estimate(force_n);
            Ok(())
        })
    }

    /// Intervals of track progress (0-1) during which the dome is over a nut.
    fn nut_regions(&self) -> PyResult<Vec<(f64, f64)>> {
        let mut st = self.state()?;
        let EnvState { episode, poisoned, .. } = &mut *st;
        guard(poisoned, || Ok(episode.scene().nut_regions()))
    }

    /// The full config of this env as compact JSON (every key, defaults filled in).
    fn config_json(&self) -> String {
        self.spec.config.to_json()
    }

    /// The default config as compact JSON (the same as `_core.default_config_json()`).
    #[staticmethod]
    fn default_config_json() -> String {
        EnvConfig::default_json()
    }

    #[getter]
    fn force_source(&self) -> &'static str {
        source_name(self.spec.source)
    }

    #[getter]
    fn action_mode(&self) -> &'static str {
        mode_name(self.spec.mode)
    }

    /// Shape of a camera frame, (3, H, W).
    #[getter]
    fn image_shape(&self) -> (usize, usize, usize) {
        self.spec.image_shape()
    }

    /// Seconds per env step.
    #[getter]
    fn control_dt(&self) -> f64 {
        self.spec.config.scene.rates.control_dt()
    }

    /// Time the track takes at the configured speed, s (the episode truncates then).
    #[getter]
    fn track_duration_s(&self) -> f64 {
        self.track_duration_s
    }

    /// Pickling gives a fresh env with the same config, which must be reset.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let me = slf.get();
        let args =
            (me.config_json(), me.force_source(), me.action_mode()).into_pyobject(slf.py())?;
        Ok((slf.get_type().into_any(), args))
    }

    fn __repr__(&self) -> String {
        let t = &self.spec.config.scene.trajectory;
        format!(
            "Env({}, speed_mm_s={}, trajectory={:?})",
            self.spec.repr_fields(),
            t.speed_mm_s,
            t.kind
        )
    }
}
