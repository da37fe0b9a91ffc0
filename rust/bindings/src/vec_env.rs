//! `VecEnv`: `env_core::VecEnv` behind a Python class, stepping with the GIL released and
//! writing into buffers allocated once.

use std::sync::{Mutex, MutexGuard};

use env_core::{EstimateScratch, StepRows, OBS_DIM};
use numpy::ndarray::{ArrayView2, ArrayView4};
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods, ToPyArray,
};
use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::config::{mode_name, source_name, EnvConfig};
use crate::env::{image_array, observation_array, EnvSpec};
use crate::error::{guard, guard_stateless, lock_state, IntoPy, Kind};
use crate::ffpm_estimator::FfpmEstimator;
use crate::info::{transition_info, Columns, INFO_FIELDS};

/// What a `VecEnv` changes as it runs, behind its lock.
#[derive(Debug)]
struct VecState {
    inner: env_core::VecEnv,
    /// Reset and not yet ended.
    live: Vec<bool>,
    render_camera: bool,
    /// Output rows of one step, and every env's `info` fields; allocated at construction.
    rows: StepRows,
    info: Columns,
    /// The Rust FFPM estimator feeding the "external" force source, if attached.
    estimator: Option<Py<FfpmEstimator>>,
    scratch: EstimateScratch,
    poisoned: bool,
}

impl VecState {
    /// Rewrites every env's info row from its latest transition.
    fn refresh_info(&mut self) {
        for (i, ep) in self.inner.envs().iter().enumerate() {
            self.info.set(i, ep.last());
        }
    }
}

/// N episodes stepped together, in parallel on a thread pool of the env's own.
///
/// Each env must be reset with `reset_one` before it is stepped. `step` can leave some envs out
/// (`mask`), so that a caller can reset those that ended and report their reset rows in the
/// same batch: a left-out env's row is its latest transition (after a reset: the reset's).
/// A VecEnv is not thread-safe: a call from a second thread while one runs raises `StateError`.
#[pyclass(module = "tactile_gym._core", name = "VecEnv", frozen)]
#[derive(Debug)]
pub struct VecEnv {
    spec: EnvSpec,
    num_envs: usize,
    threads: usize,
    state: Mutex<VecState>,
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
    fn state(&self) -> PyResult<MutexGuard<'_, VecState>> {
        lock_state(&self.state, "VecEnv")
    }

    fn check_index(&self, i: usize) -> PyResult<()> {
        let n = self.num_envs;
        if i < n {
            Ok(())
        } else {
            Err(PyIndexError::new_err(format!("env index {i} is out of range for {n} envs")))
        }
    }

    /// The actions as finite float64s, one per env.
    fn check_actions(&self, actions: &PyReadonlyArray1<'_, f64>) -> PyResult<Vec<f64>> {
        let n = self.num_envs;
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
        Ok(actions)
    }

    /// The mask as a Vec, or `None` when every env steps.
    fn check_mask(&self, mask: Option<PyReadonlyArray1<'_, bool>>) -> PyResult<Option<Vec<bool>>> {
        let n = self.num_envs;
        match mask {
            Some(m) if m.len() != n => {
                Err(Kind::Action.err(format!("mask has shape {:?}; expected ({n},)", m.shape())))
            }
            Some(m) => {
                let m: Vec<bool> = m.as_array().to_vec();
                Ok(if m.iter().all(|&x| x) { None } else { Some(m) })
            }
            None => Ok(None),
        }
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
            let spec = EnvSpec::parse(config_json, force_source, action_mode)?;
            let c = &spec.config;
            let inner = env_core::VecEnv::new(
                num_envs,
                c.scene.clone(),
                c.task.clone(),
                spec.source,
                spec.mode,
                threads,
            )
            .py_err()?;
            let state = VecState {
                inner,
                live: vec![false; num_envs],
                render_camera: false,
                rows: StepRows::new(num_envs).py_err()?,
                info: Columns::with_rows(&INFO_FIELDS, num_envs).py_err()?,
                estimator: None,
                scratch: EstimateScratch::default(),
                poisoned: false,
            };
            Ok(Self { spec, num_envs, threads, state: Mutex::new(state) })
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    fn __len__(&self) -> usize {
        self.num_envs
    }

    /// Resets env `i` with `seed`; with `config_json`, env `i` is first rebuilt with that config
    /// (domain randomisation). Returns `(observation, info)` of that env.
    #[pyo3(signature = (i, seed, config_json = None))]
    fn reset_one<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        seed: u64,
        config_json: Option<&str>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        self.check_index(i)?;
        let mut st = self.state()?;
        let render = st.render_camera;
        let VecState { inner, live, rows, info, estimator, poisoned, .. } = &mut *st;
        let est = estimator.as_ref().map(|e| e.get());
        guard(poisoned, || {
            if let Some(text) = config_json {
                let cfg = EnvConfig::from_json(text).py_err()?;
                let mut ep = self.spec.episode(Some(&cfg))?;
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
            rows.fill(i, ep).py_err()?;
            info.set(i, ep.last());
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
        &self,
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
        let n = self.num_envs;
        let actions = self.check_actions(&actions)?;
        let mask = self.check_mask(mask)?;
        let mut st = self.state()?;
        let steps = |i: usize| mask.as_ref().is_none_or(|m| m[i]);
        if let Some(i) = (0..n).find(|&i| !st.live[i] && steps(i)) {
            return Err(Kind::State.err(format!("env {i} has not been reset since it was created or its episode ended; call reset_one({i}, seed) before step()")));
        }
        let threads = self.threads;
        let VecState { inner, rows, estimator, scratch, poisoned, .. } = &mut *st;
        let est = estimator.as_ref().map(|e| e.get());
        guard(poisoned, || {
            py.detach(|| -> env_core::error::Result<()> {
                // env_core's pool hands each step to its worker threads and back, which costs
                // more than it saves for one env or one thread: those step inline.
                if mask.is_none() && n > 1 && threads != 1 {
                    inner.step(&actions, rows)?;
                } else {
                    // Also when some envs are left out (rare: the step after some ended): no
                    // masked step in env_core, so sequentially, which needs no pool of ours.
                    for (i, ep) in inner.envs_mut().iter_mut().enumerate() {
                        if steps(i) {
                            ep.step(actions[i])?;
                        }
                        rows.fill(i, ep)?;
                    }
                }
                if let Some(est) = est {
                    // One batched inference over the envs whose camera ticked.
                    est.with(|o| inner.update_estimates(o, scratch, &mut rows.obs))?;
                }
                Ok(())
            })
            .py_err()
        })?;
        st.refresh_info();
        let VecState { live, rows, info, .. } = &mut *st;
        for ((l, te), tr) in live.iter_mut().zip(&rows.terminated).zip(&rows.truncated) {
            if *te || *tr {
                *l = false;
            }
        }
        let d = PyDict::new(py);
        info.insert_into(py, &d)?;
        Ok((
            arr2(py, &rows.obs, OBS_DIM)?,
            arr1(py, &rows.reward),
            arr1(py, &rows.terminated),
            arr1(py, &rows.truncated),
            d,
        ))
    }

    /// Feeds the "external" force source of all envs from one Rust `FfpmEstimator` built for
    /// `num_envs` envs; frames of the envs whose camera ticked run in one batched call inside
    /// `step`. Takes effect from each env's next reset.
    fn attach_estimator(&self, estimator: Py<FfpmEstimator>) -> PyResult<()> {
        self.spec.check_estimator(estimator.get(), self.num_envs)?;
        self.set_render_camera(true)?;
        self.state()?.estimator = Some(estimator);
        Ok(())
    }

    /// Every env's current observation, (N, 8) (after `set_external_estimates`, with the new
    /// estimates).
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut st = self.state()?;
        let VecState { inner, rows, poisoned, .. } = &mut *st;
        guard(poisoned, || {
            for (i, ep) in inner.envs().iter().enumerate() {
                ep.observation(&mut rows.obs[i * OBS_DIM..(i + 1) * OBS_DIM]).py_err()?;
            }
            arr2(py, &rows.obs, OBS_DIM)
        })
    }

    /// Every env's latest camera frame, a uint8 copy of shape (N, 3, H, W).
    fn images<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray4<u8>>> {
        let (c, h, w) = self.spec.image_shape();
        let shape = (self.num_envs, c, h, w);
        let mut st = self.state()?;
        let VecState { inner, poisoned, .. } = &mut *st;
        guard(poisoned, || {
            let mut out = env_core::memory::filled("images", inner.images_len(), 0u8).py_err()?;
            inner.images(&mut out).py_err()?;
            let view = ArrayView4::from_shape(shape, &out).map_err(|e| {
                crate::error::TactileGymError::new_err(format!("internal error: images: {e}"))
            })?;
            Ok(view.to_pyarray(py))
        })
    }

    /// The latest camera frame of env `i`, (3, H, W).
    fn image<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        self.check_index(i)?;
        let mut st = self.state()?;
        let VecState { inner, poisoned, .. } = &mut *st;
        guard(poisoned, || image_array(py, &inner.envs()[i]))
    }

    /// Turns every env's camera renderer on or off.
    fn set_render_camera(&self, on: bool) -> PyResult<()> {
        let mut st = self.state()?;
        let VecState { inner, poisoned, render_camera, .. } = &mut *st;
        guard(poisoned, || {
            for ep in inner.envs_mut() {
                ep.set_render_camera(on);
            }
            *render_camera = on;
            Ok(())
        })
    }

    #[getter]
    fn render_camera(&self) -> PyResult<bool> {
        Ok(self.state()?.render_camera)
    }

    /// Sets each env's external force estimate from `forces_n` (float64, (N, 3)).
    fn set_external_estimates(&self, forces_n: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let n = self.num_envs;
        if forces_n.shape() != [n, 3] {
            return Err(Kind::Action
                .err(format!("forces_n has shape {:?}; expected ({n}, 3)", forces_n.shape())));
        }
        let f = forces_n.as_array();
        if f.iter().any(|v| !v.is_finite()) {
            return Err(Kind::Action.err("external force estimates must be finite"));
        }
        let mut st = self.state()?;
        let VecState { inner, poisoned, .. } = &mut *st;
        guard(poisoned, || {
            for (i, ep) in inner.envs_mut().iter_mut().enumerate() {
                ep.set_external_estimate([f[[i, 0]], f[[i, 1]], f[[i, 2]]]);
            }
            Ok(())
        })
    }

    /// Intervals of track progress during which env `i`'s dome is over a nut.
    fn nut_regions(&self, i: usize) -> PyResult<Vec<(f64, f64)>> {
        self.check_index(i)?;
        let mut st = self.state()?;
        let VecState { inner, poisoned, .. } = &mut *st;
        guard(poisoned, || Ok(inner.envs()[i].scene().nut_regions()))
    }

    /// Time env `i`'s track takes at its speed, s.
    fn track_duration_s(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.state()?.inner.envs()[i].scene().trajectory().duration_s())
    }

    /// The config of env `i` (it differs from the others after a `reset_one` with a config), or
    /// with `i=None` the config the VecEnv was built with.
    #[pyo3(signature = (i = None))]
    fn config_json(&self, i: Option<usize>) -> PyResult<String> {
        match i {
            None => Ok(self.spec.config.to_json()),
            Some(i) => {
                self.check_index(i)?;
                let st = self.state()?;
                let ep = &st.inner.envs()[i];
                Ok(EnvConfig { scene: ep.scene().config().clone(), task: ep.task().clone() }
                    .to_json())
            }
        }
    }

    #[getter]
    fn force_source(&self) -> &'static str {
        source_name(self.spec.source)
    }

    #[getter]
    fn action_mode(&self) -> &'static str {
        mode_name(self.spec.mode)
    }

    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    #[getter]
    fn image_shape(&self) -> (usize, usize, usize) {
        self.spec.image_shape()
    }

    #[getter]
    fn control_dt(&self) -> f64 {
        self.spec.config.scene.rates.control_dt()
    }

    /// Pickling gives a fresh VecEnv with the construction config, whose envs must be reset.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let me = slf.get();
        let args = (
            me.spec.config.to_json(),
            me.num_envs,
            me.force_source(),
            me.action_mode(),
            me.threads,
        )
            .into_pyobject(slf.py())?;
        Ok((slf.get_type().into_any(), args))
    }

    fn __repr__(&self) -> String {
        format!("VecEnv(num_envs={}, {})", self.num_envs, self.spec.repr_fields())
    }
}
