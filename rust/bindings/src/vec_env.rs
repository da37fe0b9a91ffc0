//! `VecEnv`: `env_core::VecEnv` behind a Python class, stepping with the GIL released and
//! writing into buffers allocated once.

use env_core::{ActionMode, Episode, ForceSource, StepBuffers, Transition, OBS_DIM};
use numpy::ndarray::{ArrayView2, ArrayView4};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods, ToPyArray,
};
use pyo3::exceptions::PyIndexError;
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::config::{mode_name, parse_mode, parse_source, source_name, EnvConfig};
use crate::env::{image_array, observation_array};
use crate::error::{guard, guard_stateless, to_pyerr, IntoPy, Kind};
use crate::ffpm_estimator::FfpmEstimator;
use crate::info::transition_info;

/// Output buffers of one step, row-major per env; allocated at construction.
#[derive(Debug, Default)]
struct Buffers {
    obs: Vec<f64>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    force_true: Vec<f64>,
    force_estimate: Vec<f64>,
    progress: Vec<f64>,
    camera_ticked: Vec<bool>,
    // Filled from each env's last transition after the step.
    wrench_measured: Vec<f64>,
    position_m: Vec<f64>,
    time_s: Vec<f64>,
    command_m_s: Vec<f64>,
    reward_tracking: Vec<f64>,
    reward_contact_loss: Vec<f64>,
    reward_safety: Vec<f64>,
    reward_unfinished: Vec<f64>,
    in_nut_region: Vec<bool>,
    normal_velocity_m_s: Vec<f64>,
    frame_index: Vec<i64>,
    normal_load_n: Vec<f64>,
    nut_share: Vec<f64>,
    slip_speed_m_s: Vec<f64>,
}

impl Buffers {
    fn new(n: usize) -> Self {
        Self {
            obs: vec![0.0; n * OBS_DIM],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            force_true: vec![0.0; n * 3],
            force_estimate: vec![0.0; n * 3],
            progress: vec![0.0; n],
            camera_ticked: vec![false; n],
            wrench_measured: vec![0.0; n * 6],
            position_m: vec![0.0; n * 3],
            time_s: vec![0.0; n],
            command_m_s: vec![0.0; n],
            reward_tracking: vec![0.0; n],
            reward_contact_loss: vec![0.0; n],
            reward_safety: vec![0.0; n],
            reward_unfinished: vec![0.0; n],
            in_nut_region: vec![false; n],
            normal_velocity_m_s: vec![0.0; n],
            frame_index: vec![0; n],
            normal_load_n: vec![0.0; n],
            nut_share: vec![0.0; n],
            slip_speed_m_s: vec![0.0; n],
        }
    }

    /// Row `i` of the buffers env_core's step does not fill.
    fn fill_extras(&mut self, i: usize, t: &Transition) {
        let s = &t.scene;
        self.wrench_measured[i * 6..i * 6 + 6].copy_from_slice(&s.wrench_measured);
        self.position_m[i * 3..i * 3 + 3].copy_from_slice(&s.position_m);
        self.time_s[i] = s.time_s;
        self.command_m_s[i] = t.command_m_s;
        self.reward_tracking[i] = t.reward_tracking;
        self.reward_contact_loss[i] = t.reward_contact_loss;
        self.reward_safety[i] = t.reward_safety;
        self.reward_unfinished[i] = t.reward_unfinished;
        self.in_nut_region[i] = s.in_nut_region;
        self.normal_velocity_m_s[i] = s.normal_velocity_m_s;
        self.frame_index[i] = i64::try_from(s.frame_index).unwrap_or(i64::MAX);
        self.normal_load_n[i] = s.contact.normal_load_n;
        self.nut_share[i] = s.contact.nut_share;
        self.slip_speed_m_s[i] = s.contact.slip_speed_m_s;
    }

    /// Every field of row `i`, from an env's latest transition and observation.
    fn fill_row(&mut self, i: usize, ep: &Episode) -> env_core::error::Result<()> {
        let t = ep.last();
        ep.observation(&mut self.obs[i * OBS_DIM..(i + 1) * OBS_DIM])?;
        self.reward[i] = t.reward;
        self.terminated[i] = t.terminated;
        self.truncated[i] = t.truncated;
        self.force_true[i * 3..i * 3 + 3].copy_from_slice(&t.force_true);
        self.force_estimate[i * 3..i * 3 + 3].copy_from_slice(&t.force_estimate);
        self.progress[i] = t.scene.progress;
        self.camera_ticked[i] = t.scene.camera_ticked;
        self.fill_extras(i, t);
        Ok(())
    }
}

/// N episodes stepped together, in parallel on a thread pool of the env's own.
///
/// Each env must be reset with `reset_one` before it is stepped. `step` can leave some envs out
/// (`mask`), so that a caller can reset those that ended and report their reset rows in the
/// same batch: a left-out env's row is its latest transition (after a reset: the reset's).
#[pyclass(module = "tactile_gym._core", name = "VecEnv")]
#[derive(Debug)]
pub struct VecEnv {
    inner: env_core::VecEnv,
    config: EnvConfig,
    source: ForceSource,
    mode: ActionMode,
    threads: usize,
    /// Reset and not yet ended.
    live: Vec<bool>,
    render_camera: bool,
    bufs: Buffers,
    /// The Rust FFPM estimator feeding the "external" force source, if attached.
    estimator: Option<Py<FfpmEstimator>>,
    scratch: env_core::EstimateScratch,
    poisoned: bool,
}

fn arr1<'py, T: numpy::Element + Copy>(py: Python<'py>, v: &[T]) -> Bound<'py, PyArray1<T>> {
    PyArray1::from_slice(py, v)
}

fn arr2<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    v: &[T],
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let view = ArrayView2::from_shape((v.len() / cols, cols), v).map_err(|e| {
        crate::error::TactileGymError::new_err(format!("internal error: buffer shape: {e}"))
    })?;
    Ok(view.to_pyarray(py))
}

impl VecEnv {
    fn check_index(&self, i: usize) -> PyResult<()> {
        let n = self.inner.len();
        if i < n {
            Ok(())
        } else {
            Err(PyIndexError::new_err(format!("env index {i} is out of range for {n} envs")))
        }
    }

    fn info_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let b = &self.bufs;
        let d = PyDict::new(py);
        d.set_item(intern!(py, "force_true"), arr2(py, &b.force_true, 3)?)?;
        d.set_item(intern!(py, "force_estimate"), arr2(py, &b.force_estimate, 3)?)?;
        d.set_item(intern!(py, "wrench_measured"), arr2(py, &b.wrench_measured, 6)?)?;
        d.set_item(intern!(py, "position_m"), arr2(py, &b.position_m, 3)?)?;
        d.set_item(intern!(py, "progress"), arr1(py, &b.progress))?;
        d.set_item(intern!(py, "time_s"), arr1(py, &b.time_s))?;
        d.set_item(intern!(py, "command_m_s"), arr1(py, &b.command_m_s))?;
        d.set_item(intern!(py, "normal_velocity_m_s"), arr1(py, &b.normal_velocity_m_s))?;
        d.set_item(intern!(py, "reward_tracking"), arr1(py, &b.reward_tracking))?;
        d.set_item(intern!(py, "reward_contact_loss"), arr1(py, &b.reward_contact_loss))?;
        d.set_item(intern!(py, "reward_safety"), arr1(py, &b.reward_safety))?;
        d.set_item(intern!(py, "reward_unfinished"), arr1(py, &b.reward_unfinished))?;
        d.set_item(intern!(py, "in_nut_region"), arr1(py, &b.in_nut_region))?;
        d.set_item(intern!(py, "camera_ticked"), arr1(py, &b.camera_ticked))?;
        d.set_item(intern!(py, "frame_index"), arr1(py, &b.frame_index))?;
        d.set_item(intern!(py, "normal_load_n"), arr1(py, &b.normal_load_n))?;
        d.set_item(intern!(py, "nut_share"), arr1(py, &b.nut_share))?;
        d.set_item(intern!(py, "slip_speed_m_s"), arr1(py, &b.slip_speed_m_s))?;
        Ok(d)
    }
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (config_json = None, num_envs = 1, force_source = "oracle", action_mode = "velocity", threads = 0))]
    fn new(
        config_json: Option<&str>,
        num_envs: usize,
        force_source: &str,
        action_mode: &str,
        threads: usize,
    ) -> PyResult<Self> {
        guard_stateless(|| {
            let config = match config_json {
                Some(text) => EnvConfig::from_json(text).map_err(|e| to_pyerr(e.into()))?,
                None => EnvConfig { scene: Default::default(), task: Default::default() },
            };
            let source = parse_source(force_source).map_err(|e| to_pyerr(e.into()))?;
            let mode = parse_mode(action_mode).map_err(|e| to_pyerr(e.into()))?;
            let inner = env_core::VecEnv::new(
                num_envs,
                config.scene.clone(),
                config.task.clone(),
                source,
                mode,
                threads,
            )
            .py_err()?;
            Ok(Self {
                inner,
                config,
                source,
                mode,
                threads,
                live: vec![false; num_envs],
                render_camera: false,
                bufs: Buffers::new(num_envs),
                estimator: None,
                scratch: env_core::EstimateScratch::default(),
                poisoned: false,
            })
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Resets env `i` with `seed`; with `config_json`, env `i` is first rebuilt with that config
    /// (domain randomisation). Returns `(observation, info)` of that env.
    #[pyo3(signature = (i, seed, config_json = None))]
    fn reset_one<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
        seed: u64,
        config_json: Option<&str>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        self.check_index(i)?;
        let (source, mode, render) = (self.source, self.mode, self.render_camera);
        let est = self.estimator.as_ref().map(|e| e.get());
        let Self { inner, live, bufs, poisoned, .. } = self;
        guard(poisoned, || {
            if let Some(text) = config_json {
                let cfg = EnvConfig::from_json(text).map_err(|e| to_pyerr(e.into()))?;
                let mut ep = Episode::new(cfg.scene, cfg.task, source, mode).py_err()?;
                ep.set_render_camera(render);
                inner.envs_mut()[i] = ep;
            }
            live[i] = false;
            let t = match est {
                None => inner.reset_one(i, seed),
                Some(est) => est.with(|o| inner.reset_one_with(i, seed, o)),
            }
            .py_err()?;
            live[i] = true;
            let ep = &inner.envs()[i];
            bufs.fill_row(i, ep).py_err()?;
            Ok((observation_array(py, ep)?, transition_info(py, &t)?))
        })
    }

    /// Steps every env with its action (float64, shape (N,)); envs where `mask` is False are not
    /// stepped (their action is ignored) and report their latest transition.
    /// Returns `(obs (N, 8), reward (N,), terminated (N,), truncated (N,), info)`, where `info`
    /// maps the single env's info keys (`INFO_KEYS`) to arrays with one row per env.
    #[pyo3(signature = (actions, mask = None))]
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, f64>,
        mask: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyDict>,
    )> {
        let n = self.inner.len();
        if actions.len() != n {
            return Err(Kind::Action.err(format!(
                "actions has shape {:?}; expected ({n},), one per env",
                actions.shape()
            )));
        }
        let actions: Vec<f64> = actions.as_array().to_vec();
        if let Some((i, a)) = actions.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(Kind::Action.err(format!(
                "action of env {i} is {a}; actions must be finite numbers in [-1, 1]"
            )));
        }
        let mask: Option<Vec<bool>> = match mask {
            Some(m) if m.len() != n => {
                return Err(
                    Kind::Action.err(format!("mask has shape {:?}; expected ({n},)", m.shape()))
                );
            }
            Some(m) => {
                let m: Vec<bool> = m.as_array().to_vec();
                if m.iter().all(|&x| x) {
                    None
                } else {
                    Some(m)
                }
            }
            None => None,
        };
        if let Some(i) = (0..n).find(|&i| !self.live[i] && mask.as_ref().is_none_or(|m| m[i])) {
            return Err(Kind::State.err(format!("env {i} has not been reset since it was created or its episode ended; call reset_one({i}, seed) before step()")));
        }
        let est = self.estimator.as_ref().map(|e| e.get());
        let Self { inner, live, bufs, poisoned, threads, scratch, .. } = self;
        let threads = *threads;
        guard(poisoned, || {
            py.detach(|| -> env_core::error::Result<()> {
                // env_core's pool hands each step to its worker threads and back, which costs
                // more than it saves for one env or one thread: those step inline.
                let parallel = n > 1 && threads != 1;
                match &mask {
                    None if parallel => {
                        let Buffers {
                            obs,
                            reward,
                            terminated,
                            truncated,
                            force_true,
                            force_estimate,
                            progress,
                            camera_ticked,
                            ..
                        } = bufs;
                        inner.step(
                            &actions,
                            StepBuffers {
                                obs,
                                reward,
                                terminated,
                                truncated,
                                force_true,
                                force_estimate,
                                progress,
                                camera_ticked,
                            },
                        )?;
                        for (i, ep) in inner.envs().iter().enumerate() {
                            bufs.fill_extras(i, ep.last());
                        }
                    }
                    // Also when some envs are left out (rare: the step after some ended): no
                    // masked step in env_core, so sequentially, which needs no pool of ours.
                    _ => {
                        for (i, ep) in inner.envs_mut().iter_mut().enumerate() {
                            if mask.as_ref().is_none_or(|m| m[i]) {
                                ep.step(actions[i])?;
                            }
                            bufs.fill_row(i, ep)?;
                        }
                    }
                }
                if let Some(est) = est {
                    // One batched inference over the envs whose camera ticked.
                    est.with(|o| {
                        inner.update_estimates(o, scratch, &mut bufs.obs, &mut bufs.force_estimate)
                    })?;
                }
                Ok(())
            })
            .py_err()?;
            for ((l, te), tr) in live.iter_mut().zip(&bufs.terminated).zip(&bufs.truncated) {
                if *te || *tr {
                    *l = false;
                }
            }
            Ok(())
        })?;
        let b = &self.bufs;
        Ok((
            arr2(py, &b.obs, OBS_DIM)?,
            arr1(py, &b.reward),
            arr1(py, &b.terminated),
            arr1(py, &b.truncated),
            self.info_dict(py)?,
        ))
    }

    /// Feeds the "external" force source of all envs from one Rust `FfpmEstimator` built for
    /// `num_envs` envs; frames of the envs whose camera ticked run in one batched call inside
    /// `step`. Takes effect from each env's next reset.
    fn attach_estimator(&mut self, estimator: Py<FfpmEstimator>) -> PyResult<()> {
        if self.source != ForceSource::External {
            return Err(crate::error::config_error(
                "force_source",
                "an estimator needs force_source=\"external\"",
            ));
        }
        let cam = &self.config.scene.camera;
        estimator
            .get()
            .check_fits(self.inner.len(), 3 * cam.width_px as usize * cam.height_px as usize)?;
        self.set_render_camera(true)?;
        self.estimator = Some(estimator);
        Ok(())
    }

    /// Every env's current observation, (N, 8) (after `set_external_estimates`, with the new
    /// estimates).
    fn observations<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let Self { inner, bufs, poisoned, .. } = self;
        guard(poisoned, || {
            for (i, ep) in inner.envs().iter().enumerate() {
                ep.observation(&mut bufs.obs[i * OBS_DIM..(i + 1) * OBS_DIM]).py_err()?;
            }
            arr2(py, &bufs.obs, OBS_DIM)
        })
    }

    /// Every env's latest camera frame, a uint8 copy of shape (N, 3, H, W).
    fn images<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray4<u8>>> {
        let cam = &self.config.scene.camera;
        let shape = (self.inner.len(), 3, cam.height_px as usize, cam.width_px as usize);
        let Self { inner, poisoned, .. } = self;
        guard(poisoned, || {
            let mut out = vec![0u8; shape.0 * shape.1 * shape.2 * shape.3];
            inner.images(&mut out).py_err()?;
            let view = ArrayView4::from_shape(shape, &out).map_err(|e| {
                crate::error::TactileGymError::new_err(format!("internal error: images: {e}"))
            })?;
            Ok(view.to_pyarray(py))
        })
    }

    /// The latest camera frame of env `i`, (3, H, W).
    fn image<'py>(&mut self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        self.check_index(i)?;
        let Self { inner, poisoned, .. } = self;
        guard(poisoned, || image_array(py, &inner.envs()[i]))
    }

    /// Turns every env's camera renderer on or off.
    fn set_render_camera(&mut self, on: bool) -> PyResult<()> {
        let Self { inner, poisoned, .. } = self;
        guard(poisoned, || {
            for ep in inner.envs_mut() {
                ep.set_render_camera(on);
            }
            Ok(())
        })?;
        self.render_camera = on;
        Ok(())
    }

    #[getter]
    fn render_camera(&self) -> bool {
        self.render_camera
    }

    /// Sets each env's external force estimate from `forces_n` (float64, (N, 3)).
    fn set_external_estimates(&mut self, forces_n: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let n = self.inner.len();
        if forces_n.shape() != [n, 3] {
            return Err(Kind::Action
                .err(format!("forces_n has shape {:?}; expected ({n}, 3)", forces_n.shape())));
        }
        let f = forces_n.as_array();
        if f.iter().any(|v| !v.is_finite()) {
            return Err(Kind::Action.err("external force estimates must be finite"));
        }
        let Self { inner, poisoned, .. } = self;
        guard(poisoned, || {
            for (i, ep) in inner.envs_mut().iter_mut().enumerate() {
                ep.set_external_estimate([f[[i, 0]], f[[i, 1]], f[[i, 2]]]);
            }
            Ok(())
        })
    }

    /// Intervals of track progress during which env `i`'s dome is over a nut.
    fn nut_regions(&mut self, i: usize) -> PyResult<Vec<(f64, f64)>> {
        self.check_index(i)?;
        let Self { inner, poisoned, .. } = self;
        guard(poisoned, || Ok(inner.envs()[i].scene().nut_regions()))
    }

    /// Time env `i`'s track takes at its speed, s.
    fn track_duration_s(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.envs()[i].scene().trajectory().duration_s())
    }

    /// The config of env `i` (it differs from the others after a `reset_one` with a config), or
    /// with `i=None` the config the VecEnv was built with.
    #[pyo3(signature = (i = None))]
    fn config_json(&self, i: Option<usize>) -> PyResult<String> {
        match i {
            None => Ok(self.config.to_json()),
            Some(i) => {
                self.check_index(i)?;
                let ep = &self.inner.envs()[i];
                Ok(EnvConfig { scene: ep.scene().config().clone(), task: ep.task().clone() }
                    .to_json())
            }
        }
    }

    #[getter]
    fn force_source(&self) -> &'static str {
        source_name(self.source)
    }

    #[getter]
    fn action_mode(&self) -> &'static str {
        mode_name(self.mode)
    }

    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    #[getter]
    fn image_shape(&self) -> (usize, usize, usize) {
        let cam = &self.config.scene.camera;
        (3, cam.height_px as usize, cam.width_px as usize)
    }

    #[getter]
    fn control_dt(&self) -> f64 {
        self.config.scene.rates.control_dt()
    }

    /// Pickling gives a fresh VecEnv with the construction config, whose envs must be reset.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let me = slf.borrow();
        let args = (
            me.config.to_json(),
            me.inner.len(),
            source_name(me.source),
            mode_name(me.mode),
            me.threads,
        )
            .into_pyobject(py)?;
        Ok((slf.get_type().into_any(), args))
    }

    fn __repr__(&self) -> String {
        format!(
            "VecEnv(num_envs={}, force_source={:?}, action_mode={:?})",
            self.inner.len(),
            source_name(self.source),
            mode_name(self.mode)
        )
    }
}
