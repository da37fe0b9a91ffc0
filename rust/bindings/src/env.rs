//! `Env`: one `env_core::Episode` behind a Python class.

use env_core::{ActionMode, Episode, ExternalEstimator, ForceSource, OBS_DIM};
use numpy::ndarray::ArrayView3;
use numpy::{PyArray1, PyArray3, ToPyArray};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::config::{mode_name, parse_mode, parse_source, source_name, EnvConfig};
use crate::error::{guard, guard_stateless, to_pyerr, IntoPy, Kind};
use crate::ffpm_estimator::FfpmEstimator;
use crate::info::transition_info;

/// Builds an episode from a JSON config (missing keys: the paper's defaults).
pub fn build_episode(
    config_json: Option<&str>,
    force_source: &str,
    action_mode: &str,
) -> PyResult<(Episode, EnvConfig, ForceSource, ActionMode)> {
    let config = match config_json {
        Some(text) => EnvConfig::from_json(text).map_err(|e| to_pyerr(e.into()))?,
        None => EnvConfig { scene: Default::default(), task: Default::default() },
    };
    let source = parse_source(force_source).map_err(|e| to_pyerr(e.into()))?;
    let mode = parse_mode(action_mode).map_err(|e| to_pyerr(e.into()))?;
    let episode = Episode::new(config.scene.clone(), config.task.clone(), source, mode).py_err()?;
    Ok((episode, config, source, mode))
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

/// One simulated episode of the sliding force-tracking task.
///
/// `config_json` is one JSON object: the scene's sections (`plate`, `nuts`, `trajectory`,
/// `tactip`, `robot`, `ft`, `camera`, `rates`) and `task`; missing keys take the paper's
/// defaults, unknown keys raise `ConfigError`. The env must be reset before it is stepped.
#[pyclass(module = "tactile_gym._core", name = "Env")]
#[derive(Debug)]
pub struct Env {
    episode: Episode,
    /// The Rust FFPM estimator feeding the "external" force source, if attached.
    estimator: Option<Py<FfpmEstimator>>,
    config: EnvConfig,
    source: ForceSource,
    mode: ActionMode,
    render_camera: bool,
    poisoned: bool,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (config_json = None, force_source = "oracle", action_mode = "velocity"))]
    fn new(config_json: Option<&str>, force_source: &str, action_mode: &str) -> PyResult<Self> {
        guard_stateless(|| {
            let (episode, config, source, mode) =
                build_episode(config_json, force_source, action_mode)?;
            Ok(Self {
                episode,
                estimator: None,
                config,
                source,
                mode,
                render_camera: false,
                poisoned: false,
            })
        })
    }

    /// Starts an episode; returns `(observation, info)`.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        let episode = &mut self.episode;
        let est = self.estimator.as_ref().map(|e| e.get());
        guard(&mut self.poisoned, || {
            let t = py
                .detach(|| -> env_core::error::Result<env_core::Transition> {
                    let t = episode.reset(seed)?;
                    match est {
                        None => Ok(t),
                        Some(est) => est.with(|o| {
                            o.reset_env(0).map_err(env_core::EnvError::Estimator)?;
                            episode.update_from(0, o)?;
                            Ok(*episode.last())
                        }),
                    }
                })
                .py_err()?;
            Ok((observation_array(py, episode)?, transition_info(py, &t)?))
        })
    }

    /// Feeds the "external" force source from a Rust `FfpmEstimator` (for one env): from the
    /// next reset on, every camera frame goes through FFPM (and EWRC) inside `step`.
    fn attach_estimator(&mut self, estimator: Py<FfpmEstimator>) -> PyResult<()> {
        if self.source != ForceSource::External {
            return Err(crate::error::config_error(
                "force_source",
                "an estimator needs force_source=\"external\"",
            ));
        }
        let cam = &self.config.scene.camera;
        estimator.get().check_fits(1, 3 * cam.width_px as usize * cam.height_px as usize)?;
        self.set_render_camera(true)?;
        self.estimator = Some(estimator);
        Ok(())
    }

    /// Applies `action` in [-1, 1] (clipped); returns `(obs, reward, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: f64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, bool, Bound<'py, PyDict>)> {
        let episode = &mut self.episode;
        let est = self.estimator.as_ref().map(|e| e.get());
        guard(&mut self.poisoned, || {
            // Detached, so that envs in other Python threads step at the same time.
            let t = py
                .detach(|| -> env_core::error::Result<env_core::Transition> {
                    let t = episode.step(action)?;
                    match est {
                        None => Ok(t),
                        Some(est) => est.with(|o| {
                            episode.update_from(0, o)?;
                            Ok(*episode.last())
                        }),
                    }
                })
                .py_err()?;
            Ok((
                observation_array(py, episode)?,
                t.reward,
                t.terminated,
                t.truncated,
                transition_info(py, &t)?,
            ))
        })
    }

    /// The current observation (after `set_external_estimate`, it carries the new estimate).
    fn observation<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let episode = &self.episode;
        guard(&mut self.poisoned, || observation_array(py, episode))
    }

    /// The latest camera frame, a uint8 copy of shape (3, H, W). Frames are only rendered while
    /// `set_render_camera(True)`.
    fn image<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let episode = &self.episode;
        guard(&mut self.poisoned, || image_array(py, episode))
    }

    /// Turns the camera renderer on or off (it never changes the physics).
    fn set_render_camera(&mut self, on: bool) -> PyResult<()> {
        let episode = &mut self.episode;
        guard(&mut self.poisoned, || {
            episode.set_render_camera(on);
            Ok(())
        })?;
        self.render_camera = on;
        Ok(())
    }

    #[getter]
    fn render_camera(&self) -> bool {
        self.render_camera
    }

    /// Sets the force estimate `[fx, fy, fz]` (N) that the observation carries when the force
    /// source is "external".
    fn set_external_estimate(&mut self, force_n: [f64; 3]) -> PyResult<()> {
        if force_n.iter().any(|f| !f.is_finite()) {
            return Err(
                Kind::Action.err(format!("external force estimate {force_n:?} is not finite"))
            );
        }
        let episode = &mut self.episode;
        guard(&mut self.poisoned, || {
            episode.set_external_estimate(force_n);
            Ok(())
        })
    }

    /// Intervals of track progress (0-1) during which the dome is over a nut.
    fn nut_regions(&mut self) -> PyResult<Vec<(f64, f64)>> {
        let episode = &self.episode;
        guard(&mut self.poisoned, || Ok(episode.scene().nut_regions()))
    }

    /// The full config of this env as compact JSON (every key, defaults filled in).
    fn config_json(&self) -> String {
        self.config.to_json()
    }

    /// The default config as compact JSON.
    #[staticmethod]
    fn default_config_json() -> String {
        EnvConfig::default_json()
    }

    #[getter]
    fn force_source(&self) -> &'static str {
        source_name(self.source)
    }

    #[getter]
    fn action_mode(&self) -> &'static str {
        mode_name(self.mode)
    }

    /// Shape of a camera frame, (3, H, W).
    #[getter]
    fn image_shape(&self) -> (usize, usize, usize) {
        let cam = &self.config.scene.camera;
        (3, cam.height_px as usize, cam.width_px as usize)
    }

    /// Seconds per env step.
    #[getter]
    fn control_dt(&self) -> f64 {
        self.config.scene.rates.control_dt()
    }

    /// Time the track takes at the configured speed, s (the episode truncates then).
    #[getter]
    fn track_duration_s(&self) -> f64 {
        self.episode.scene().trajectory().duration_s()
    }

    /// Pickling gives a fresh env with the same config, which must be reset.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let me = slf.borrow();
        let args = PyTuple::new(
            py,
            [me.config.to_json(), source_name(me.source).to_owned(), mode_name(me.mode).to_owned()],
        )?;
        Ok((slf.get_type().into_any(), args))
    }

    fn __repr__(&self) -> String {
        format!(
            "Env(force_source={:?}, action_mode={:?}, speed_mm_s={}, trajectory={:?})",
            source_name(self.source),
            mode_name(self.mode),
            self.config.scene.trajectory.speed_mm_s,
            self.config.scene.trajectory.kind
        )
    }
}
