//! The Rust EWRC (`ffpm::ewrc`) for Python's tuning and scoring: its settings as JSON, and the
//! frame-rate correction and control-rate observer run over recorded numpy series.

use ffpm::{EwrcConfig, FfpmError};
use numpy::ndarray::{Array2, ArrayView1, ArrayView2};
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::error::{config_error, guard_stateless};

/// EWRC settings from JSON over the defaults (`None`: the defaults), checked; errors are
/// `ConfigError`s naming `ewrc.<field>`.
pub fn config_from_json(text: Option<&str>) -> PyResult<EwrcConfig> {
    let Some(text) = text else {
        return Ok(EwrcConfig::default());
    };
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| config_error("ewrc", format!("not valid JSON: {e}")))?;
    if !value.is_object() {
        // serde would read a struct from a JSON array too, by position.
        return Err(config_error("ewrc", "must be a JSON object of EWRC settings"));
    }
    let cfg: EwrcConfig = serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let field = if path == "." { "ewrc".to_owned() } else { format!("ewrc.{path}") };
        config_error(&field, e.into_inner().to_string())
    })?;
    cfg.validate().map_err(ffpm_error)?;
    Ok(cfg)
}

/// The default EWRC settings (`ffpm::EwrcConfig::default()`) as compact JSON.
#[pyfunction]
pub fn default_ewrc_json() -> PyResult<String> {
    serde_json::to_string(&EwrcConfig::default())
        .map_err(|e| crate::error::TactileGymError::new_err(format!("internal error: {e}")))
}

/// The rows of an (N, 3) float64 array named `name`, each checked finite unless `finite` is false.
fn rows3(name: &str, a: ArrayView2<'_, f64>, n: usize, finite: bool) -> PyResult<Vec<[f64; 3]>> {
    if a.shape() != [n, 3] {
        return Err(config_error(name, format!("has shape {:?}; expected ({n}, 3)", a.shape())));
    }
    let rows: Vec<[f64; 3]> = a.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect();
    if let Some(i) = rows.iter().position(|r| finite && !r.iter().all(|v| v.is_finite())) {
        return Err(config_error(name, format!("row {i} is {:?}; it must be finite", rows[i])));
    }
    Ok(rows)
}

fn to_array<'py>(py: Python<'py>, rows: &[[f64; 3]]) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((rows.len(), 3), |(i, k)| rows[i][k]).into_pyarray(py)
}

/// An EWRC error as a `ConfigError` naming `ewrc.<field>` (or `ewrc`).
fn ffpm_error(e: FfpmError) -> PyErr {
    match e {
        FfpmError::Config { field, message } => config_error(&format!("ewrc.{field}"), message),
        other => config_error("ewrc", other.to_string()),
    }
}

/// EWRC over one recorded episode at frame rate (Eq. 14): `fp` (N, 3) the FFPM force of each
/// camera frame, `fr_arrived` (N, 3) the F/T reading that arrives at each frame (the reading of
/// frame t − delay_frames; earlier rows are never used, a non-finite one counts as missing).
/// Returns `(F_c, S)`, both (N, 3): the corrected force and the correction of every frame.
/// `config_json`: EWRC settings over the defaults.
#[pyfunction]
#[pyo3(signature = (fp, fr_arrived, config_json = None))]
#[allow(clippy::type_complexity)]
pub fn ewrc_correct<'py>(
    py: Python<'py>,
    fp: PyReadonlyArray2<'py, f64>,
    fr_arrived: PyReadonlyArray2<'py, f64>,
    config_json: Option<&str>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
    guard_stateless(|| {
        let cfg = config_from_json(config_json)?;
        let n = fp.as_array().shape()[0];
        let fp = rows3("fp", fp.as_array(), n, true)?;
        let fr = rows3("fr_arrived", fr_arrived.as_array(), n, false)?;
        let out = py.detach(|| ffpm::correct_frames(&fp, &fr, &cfg)).map_err(ffpm_error)?;
        let (fc, s): (Vec<[f64; 3]>, Vec<[f64; 3]>) = out.into_iter().unzip();
        Ok((to_array(py, &fc), to_array(py, &s)))
    })
}

/// EWRC at control rate over one recorded episode, as the env's observer runs it (Eq. 14 at
/// each camera frame, the P-step prediction of Eq. 16–21 on the control ticks between):
/// `ticked` (N,) bool the camera ticked at row i (row 0, the reset, must), `fp_held` (N, 3) the
/// FFPM force of the newest frame after row i, `fr_arrived` (N, 3) the F/T reading handed over
/// at row i (both read only where a frame ticked). Returns the estimate after every row,
/// (N, 3). `config_json`: EWRC settings over the defaults.
#[pyfunction]
#[pyo3(signature = (ticked, fp_held, fr_arrived, config_json = None))]
pub fn ewrc_observe<'py>(
    py: Python<'py>,
    ticked: PyReadonlyArray1<'py, bool>,
    fp_held: PyReadonlyArray2<'py, f64>,
    fr_arrived: PyReadonlyArray2<'py, f64>,
    config_json: Option<&str>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    guard_stateless(|| {
        let cfg = config_from_json(config_json)?;
        let ticked: ArrayView1<'_, bool> = ticked.as_array();
        let n = ticked.len();
        if ticked.first() == Some(&false) {
            return Err(config_error("ticked", "row 0 (the reset) must carry a camera frame"));
        }
        let ticked = ticked.to_vec();
        // Rows without a frame are never read, so only the ticked ones must be finite.
        let fp = rows3("fp_held", fp_held.as_array(), n, false)?;
        if let Some(i) = (0..n).find(|&i| ticked[i] && !fp[i].iter().all(|v| v.is_finite())) {
            return Err(config_error(
                "fp_held",
                format!("row {i} is {:?}; it must be finite", fp[i]),
            ));
        }
        let fr = rows3("fr_arrived", fr_arrived.as_array(), n, false)?;
        let out = py.detach(|| ffpm::observe_rows(&ticked, &fp, &fr, &cfg)).map_err(ffpm_error)?;
        Ok(to_array(py, &out))
    })
}
