//! The one table of per-step fields that cross into Python: a single env's `info` dict, the
//! vector env's per-env `info` arrays and the rollout trace are all built from it, and its names
//! are `_core.INFO_KEYS`.

use env_core::{EnvError, Transition};
use numpy::ndarray::ArrayView2;
use numpy::{PyArray1, ToPyArray};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyString};

/// One field's value in one transition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Real(f64),
    Flag(bool),
    Count(i64),
    Vec3([f64; 3]),
    Wrench([f64; 6]),
}

/// A named field and how to read it from a transition.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    pub name: &'static str,
    pub read: fn(&Transition) -> Value,
}

const fn field(name: &'static str, read: fn(&Transition) -> Value) -> Field {
    Field { name, read }
}

/// The fields of `info`, in order: one env's step gives scalars and (3,) / (6,) arrays, the
/// vector env one row per env of each.
pub const INFO_FIELDS: [Field; 18] = [
    field("force_true", |t| Value::Vec3(t.force_true)),
    field("force_estimate", |t| Value::Vec3(t.force_estimate)),
    field("wrench_measured", |t| Value::Wrench(t.scene.wrench_measured)),
    field("position_m", |t| Value::Vec3(t.scene.position_m)),
    field("progress", |t| Value::Real(t.scene.progress)),
    field("time_s", |t| Value::Real(t.scene.time_s)),
    field("command_m_s", |t| Value::Real(t.command_m_s)),
    field("normal_velocity_m_s", |t| Value::Real(t.scene.normal_velocity_m_s)),
    field("reward_tracking", |t| Value::Real(t.reward_tracking)),
    field("reward_contact_loss", |t| Value::Real(t.reward_contact_loss)),
    field("reward_safety", |t| Value::Real(t.reward_safety)),
    field("reward_unfinished", |t| Value::Real(t.reward_unfinished)),
    field("in_nut_region", |t| Value::Flag(t.scene.in_nut_region)),
    field("camera_ticked", |t| Value::Flag(t.scene.camera_ticked)),
    field("frame_index", |t| Value::Count(i64::try_from(t.scene.frame_index).unwrap_or(i64::MAX))),
    field("normal_load_n", |t| Value::Real(t.scene.contact.normal_load_n)),
    field("nut_share", |t| Value::Real(t.scene.contact.nut_share)),
    field("slip_speed_m_s", |t| Value::Real(t.scene.contact.slip_speed_m_s)),
];

/// The fields of `rollout_controller`'s trace, in order (one row per sample).
pub const TRACE_FIELDS: [Field; 9] = [
    field("time_s", |t| Value::Real(t.scene.time_s)),
    field("force_true", |t| Value::Vec3(t.force_true)),
    field("force_measured", |t| {
        let w = t.scene.wrench_measured;
        Value::Vec3([w[0], w[1], w[2]])
    }),
    field("force_estimate", |t| Value::Vec3(t.force_estimate)),
    field("position_m", |t| Value::Vec3(t.scene.position_m)),
    field("in_nut_region", |t| Value::Flag(t.scene.in_nut_region)),
    field("progress", |t| Value::Real(t.scene.progress)),
    field("command_m_s", |t| Value::Real(t.command_m_s)),
    field("reward", |t| Value::Real(t.reward)),
];

/// `INFO_FIELDS`' names, exposed as `_core.INFO_KEYS`.
pub const INFO_KEYS: [&str; INFO_FIELDS.len()] = {
    let mut keys = [""; INFO_FIELDS.len()];
    let mut i = 0;
    while i < keys.len() {
        keys[i] = INFO_FIELDS[i].name;
        i += 1;
    }
    keys
};

/// `INFO_KEYS` as interned Python strings, made once (a step builds a dict from them).
fn info_keys(py: Python<'_>) -> &[Py<PyString>] {
    static KEYS: PyOnceLock<Vec<Py<PyString>>> = PyOnceLock::new();
    KEYS.get_or_init(py, || INFO_KEYS.iter().map(|k| PyString::intern(py, k).unbind()).collect())
}

impl Value {
    fn to_py<'py>(self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(match self {
            Value::Real(v) => v.into_pyobject(py)?.into_any(),
            Value::Flag(v) => v.into_pyobject(py)?.to_owned().into_any(),
            Value::Count(v) => v.into_pyobject(py)?.into_any(),
            Value::Vec3(v) => PyArray1::from_slice(py, &v).into_any(),
            Value::Wrench(v) => PyArray1::from_slice(py, &v).into_any(),
        })
    }
}

/// `info` of one transition: forces as float64 arrays, the rest as Python scalars.
pub fn transition_info<'py>(py: Python<'py>, t: &Transition) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (f, key) in INFO_FIELDS.iter().zip(info_keys(py)) {
        d.set_item(key.bind(py), (f.read)(t).to_py(py)?)?;
    }
    Ok(d)
}

/// One field's values over many transitions (envs or time steps), row-major.
#[derive(Debug, Clone)]
enum Column {
    Real(Vec<f64>),
    Flag(Vec<bool>),
    Count(Vec<i64>),
    Rows { data: Vec<f64>, width: usize },
}

impl Column {
    /// An empty column of the kind `value` is.
    fn of(value: Value) -> Self {
        match value {
            Value::Real(_) => Column::Real(Vec::new()),
            Value::Flag(_) => Column::Flag(Vec::new()),
            Value::Count(_) => Column::Count(Vec::new()),
            Value::Vec3(_) => Column::Rows { data: Vec::new(), width: 3 },
            Value::Wrench(_) => Column::Rows { data: Vec::new(), width: 6 },
        }
    }

    fn push(&mut self, value: Value) {
        match (self, value) {
            (Column::Real(c), Value::Real(v)) => c.push(v),
            (Column::Flag(c), Value::Flag(v)) => c.push(v),
            (Column::Count(c), Value::Count(v)) => c.push(v),
            (Column::Rows { data, .. }, Value::Vec3(v)) => data.extend_from_slice(&v),
            (Column::Rows { data, .. }, Value::Wrench(v)) => data.extend_from_slice(&v),
            // A column is made from its own field's value, so the kinds always match.
            (column, value) => debug_assert!(false, "{value:?} does not fit {column:?}"),
        }
    }

    fn set(&mut self, row: usize, value: Value) {
        match (self, value) {
            (Column::Real(c), Value::Real(v)) => c[row] = v,
            (Column::Flag(c), Value::Flag(v)) => c[row] = v,
            (Column::Count(c), Value::Count(v)) => c[row] = v,
            (Column::Rows { data, .. }, Value::Vec3(v)) => {
                data[row * 3..row * 3 + 3].copy_from_slice(&v);
            }
            (Column::Rows { data, .. }, Value::Wrench(v)) => {
                data[row * 6..row * 6 + 6].copy_from_slice(&v);
            }
            (column, value) => debug_assert!(false, "{value:?} does not fit {column:?}"),
        }
    }

    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(match self {
            Column::Real(c) => PyArray1::from_slice(py, c).into_any(),
            Column::Flag(c) => PyArray1::from_slice(py, c).into_any(),
            Column::Count(c) => PyArray1::from_slice(py, c).into_any(),
            Column::Rows { data, width } => {
                ArrayView2::from_shape((data.len() / width, *width), data)
                    .map_err(|e| {
                        crate::error::TactileGymError::new_err(format!(
                            "internal error: column: {e}"
                        ))
                    })?
                    .to_pyarray(py)
                    .into_any()
            }
        })
    }
}

/// A table's fields as columns: rows set in place (one per env) or pushed (one per time step).
#[derive(Debug, Clone)]
pub struct Columns {
    fields: &'static [Field],
    columns: Vec<Column>,
}

impl Columns {
    /// No rows yet; `push` adds them.
    pub fn empty(fields: &'static [Field]) -> Self {
        let blank = Transition::default();
        Self { fields, columns: fields.iter().map(|f| Column::of((f.read)(&blank))).collect() }
    }

    /// `rows` zeroed rows (as from a default transition); `set` overwrites them. Allocated
    /// fallibly.
    pub fn with_rows(fields: &'static [Field], rows: usize) -> Result<Self, EnvError> {
        let mut out = Self::empty(fields);
        let what = "the vector env's info buffers";
        for c in &mut out.columns {
            match c {
                Column::Real(v) => *v = env_core::memory::filled(what, rows, 0.0)?,
                Column::Flag(v) => *v = env_core::memory::filled(what, rows, false)?,
                Column::Count(v) => *v = env_core::memory::filled(what, rows, 0)?,
                Column::Rows { data, width } => {
                    *data = env_core::memory::filled(what, rows * *width, 0.0)?;
                }
            }
        }
        Ok(out)
    }

    /// Appends a row from `t`.
    pub fn push(&mut self, t: &Transition) {
        for (f, c) in self.fields.iter().zip(&mut self.columns) {
            c.push((f.read)(t));
        }
    }

    /// Overwrites row `row` from `t`.
    pub fn set(&mut self, row: usize, t: &Transition) {
        for (f, c) in self.fields.iter().zip(&mut self.columns) {
            c.set(row, (f.read)(t));
        }
    }

    /// Inserts every column into `d` under its field's name, as a numpy array.
    pub fn insert_into(&self, py: Python<'_>, d: &Bound<'_, PyDict>) -> PyResult<()> {
        for (f, c) in self.fields.iter().zip(&self.columns) {
            d.set_item(PyString::intern(py, f.name), c.to_py(py)?)?;
        }
        Ok(())
    }
}
