//! `FfpmEstimator`: the Rust FFPM (+ EWRC) force observer behind a Python class, plugged into
//! `Env` / `VecEnv` through env_core's `ExternalEstimator` seam so that inference runs inside
//! the step call, batched across the envs whose camera ticked.

use std::path::Path;
use std::sync::Mutex;

use env_core::ExternalEstimator;
use ffpm::{
    BatchEstimator, Correction, FfpmError, ForceEstimator, ForceObserver, ModelOptions,
    StreamingEstimator,
};
use pyo3::prelude::*;

use crate::error::{config_error, guard_stateless, IntoPy, Kind};

pub fn model_error(e: FfpmError) -> PyErr {
    match e {
        FfpmError::Config { field, message } => config_error(&field, message),
        other => Kind::Model.err(other.to_string()),
    }
}

/// ffpm's observer seen through env_core's seam.
#[derive(Debug)]
pub struct Observer(pub ForceObserver);

impl ExternalEstimator for Observer {
    fn observe(
        &mut self,
        env_ids: &[usize],
        frames: &[u8],
        ft_delayed: &[[f64; 3]],
    ) -> Result<(), String> {
        let ft: Vec<Option<[f64; 3]>> = ft_delayed.iter().map(|f| Some(*f)).collect();
        self.0.on_step(env_ids, frames, &ft).map_err(|e| e.to_string())
    }
    fn estimate(&self, env: usize) -> Option<[f64; 3]> {
        self.0.estimate(env)
    }
    fn reset_env(&mut self, env: usize) -> Result<(), String> {
        self.0.reset_env(env).map_err(|e| e.to_string())
    }
}

/// The streaming estimator's options for `threads` (0: one per core): that many lanes, each
/// on one ONNX Runtime thread. Splitting the batch costs far less than ONNX Runtime's thread
/// pool on the encoder's small kernels (docs/results/ffpm_bench.md) and gives the same bits.
fn lanes_of(threads: usize) -> ModelOptions {
    let lanes = match threads {
        0 => std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get),
        n => n,
    };
    ModelOptions { intra_threads: 1, lanes, ..ModelOptions::default() }
}

/// FFPM force estimation for `num_envs` envs, optionally corrected by EWRC.
///
/// `model_path`: the full model `X.onnx`; with `streaming=True` its parts `X.encoder.onnx` and
/// `X.head.onnx` are run instead (one encoder pass per new frame). `runtime_path`: the ONNX
/// Runtime shared library (the `onnxruntime` wheel's `capi/libonnxruntime.so.*`).
/// `correction`: "raw" (FFPM held between frames) or "ewrc". `ewrc_json`: EWRC parameters
/// (alpha, beta, delay_frames, horizon, prediction_steps, printed_form). A missing, corrupt or
/// mis-shaped model raises `ModelError` naming the file and the reason. `num_envs` is at most
/// 4096 (the vector env's maximum), `threads` at most 256 (0: one per core): the streaming
/// form splits a batch over that many lanes of one ONNX Runtime thread each, the full model
/// runs on that many ONNX Runtime threads.
/// Calls from several threads are serialised (the estimator holds a lock while it runs).
#[pyclass(module = "tactile_gym._core", name = "FfpmEstimator", frozen)]
#[derive(Debug)]
pub struct FfpmEstimator {
    pub observer: Mutex<Observer>,
    model_path: String,
    correction: Correction,
    num_envs: usize,
}

impl FfpmEstimator {
    /// Runs `f` on the observer; a poisoned lock (a panic mid-inference) is an error.
    pub fn with<T>(
        &self,
        f: impl FnOnce(&mut Observer) -> env_core::error::Result<T>,
    ) -> env_core::error::Result<T> {
        let mut g = self.observer.lock().map_err(|_| {
            env_core::EnvError::Estimator(
                "the FFPM estimator was broken by an earlier error".into(),
            )
        })?;
        f(&mut g)
    }

    /// Checks that this estimator fits an env of `num_envs` envs with `frame_len`-byte frames.
    pub fn check_fits(&self, num_envs: usize, frame_len: usize) -> PyResult<()> {
        let own = self.frame_len()?;
        if self.num_envs != num_envs {
            return Err(config_error(
                "ffpm_model",
                format!("the estimator serves {} envs, the env has {num_envs}", self.num_envs),
            ));
        }
        if own != frame_len {
            return Err(Kind::Model.err(format!("`{}` expects frames of {own} bytes (3 x H x W) but the camera gives {frame_len}: set camera.width_px/height_px to the model's resolution", self.model_path)));
        }
        Ok(())
    }
}

#[pymethods]
impl FfpmEstimator {
    #[new]
    #[pyo3(signature = (model_path, num_envs, runtime_path, correction = "ewrc", streaming = true, ewrc_json = None, threads = 1))]
    fn new(
        model_path: &str,
        num_envs: usize,
        runtime_path: &str,
        correction: &str,
        streaming: bool,
        ewrc_json: Option<&str>,
        threads: usize,
    ) -> PyResult<Self> {
        guard_stateless(|| {
            let correction = match correction {
                "raw" => Correction::Raw,
                "ewrc" => Correction::Ewrc,
                other => {
                    return Err(config_error(
                        "correction",
                        format!("`{other}` is not \"raw\" or \"ewrc\""),
                    ))
                }
            };
            env_core::vec_env::check_num_envs(num_envs).py_err()?;
            env_core::vec_env::check_threads(threads).py_err()?;
            let ewrc = crate::ewrc::config_from_json(ewrc_json)?;
            ffpm::init_runtime(Path::new(runtime_path)).map_err(model_error)?;
            let opts = ModelOptions { intra_threads: threads, ..ModelOptions::default() };
            // The named file is checked first, so a bad model is reported as itself.
            let full = ffpm::FfpmModel::load(model_path, &opts).map_err(model_error)?;
            // Frame stacks (or their features) and a batch of inputs per env.
            let per_env = 2 * (full.frames() + 1) * full.frame_len();
            env_core::memory::check_headroom(
                &format!("an FFPM estimator for num_envs = {num_envs} envs"),
                per_env.saturating_mul(num_envs),
            )
            .py_err()?;
            let estimator: Box<dyn ForceEstimator + Send> = if streaming {
                let parts = StreamingEstimator::load(model_path, num_envs, &lanes_of(threads))
                    .map_err(model_error)?;
                if parts.frames() != full.frames() {
                    return Err(Kind::Model.err(format!(
                        "`{model_path}` takes T = {} frames but its streaming head takes T = {}",
                        full.frames(),
                        parts.frames()
                    )));
                }
                Box::new(parts)
            } else {
                Box::new(BatchEstimator::new(full, num_envs).map_err(model_error)?)
            };
            let observer = ForceObserver::new(estimator, correction, ewrc).map_err(model_error)?;
            Ok(Self {
                observer: Mutex::new(Observer(observer)),
                model_path: model_path.to_owned(),
                correction,
                num_envs,
            })
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    #[getter]
    fn model_path(&self) -> &str {
        &self.model_path
    }

    #[getter]
    fn correction(&self) -> &'static str {
        match self.correction {
            Correction::Raw => "raw",
            Correction::Ewrc => "ewrc",
        }
    }

    /// Runs one env (index 0, reset first) through a recorded sequence, as the env would at
    /// each camera frame: `frames` (N, 3, H, W) uint8 and `ft_delayed` (N, 3), the F/T force that
    /// arrived with each frame. Returns the estimate after each frame, (N, 3) N. For evaluating
    /// the Rust path against the Python one on the same data.
    fn run_sequence<'py>(
        &self,
        py: Python<'py>,
        frames: numpy::PyReadonlyArray4<'py, u8>,
        ft_delayed: numpy::PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let (fr, ft) = (frames.as_array(), ft_delayed.as_array());
        let n = fr.shape()[0];
        if ft.shape() != [n, 3] {
            return Err(Kind::Action
                .err(format!("ft_delayed has shape {:?}; expected ({n}, 3)", ft.shape())));
        }
        let frame_len = fr.shape()[1] * fr.shape()[2] * fr.shape()[3];
        let flat: Vec<u8> = fr.iter().copied().collect();
        let readings: Vec<[f64; 3]> =
            (0..n).map(|i| [ft[[i, 0]], ft[[i, 1]], ft[[i, 2]]]).collect();
        let out = guard_stateless(|| {
            py.detach(|| {
                self.with(|o| {
                    o.reset_env(0).map_err(env_core::EnvError::Estimator)?;
                    let mut out = Vec::with_capacity(n * 3);
                    for i in 0..n {
                        o.observe(
                            &[0],
                            &flat[i * frame_len..(i + 1) * frame_len],
                            &readings[i..i + 1],
                        )
                        .map_err(env_core::EnvError::Estimator)?;
                        out.extend(o.estimate(0).unwrap_or([f64::NAN; 3]));
                    }
                    Ok(out)
                })
            })
            .map_err(crate::error::to_pyerr)
        })?;
        let arr = numpy::ndarray::Array2::from_shape_vec((n, 3), out)
            .map_err(|e| Kind::Model.err(e.to_string()))?;
        Ok(numpy::IntoPyArray::into_pyarray(arr, py))
    }

    /// Bytes of one CHW uint8 frame the model expects (3 · H · W).
    #[getter]
    fn frame_len(&self) -> PyResult<usize> {
        Ok(self
            .observer
            .lock()
            .map_err(|_| Kind::State.err("estimator lock poisoned"))?
            .0
            .frame_len())
    }
}
