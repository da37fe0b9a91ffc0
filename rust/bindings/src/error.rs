//! The Python exception tree and the one place where core errors become Python ones.
//!
//! `TactileGymError` is made by `create_exception!`; the subclasses that also derive from a
//! builtin (`ConfigError` is a `ValueError`, ...) need two bases, which `create_exception!`
//! cannot express, so they are made once with `type(name, bases, ns)` and cached.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Mutex, MutexGuard, TryLockError};

use env_core::EnvError;
use pyo3::exceptions::{PyException, PyMemoryError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

pyo3::create_exception!(
    tactile_gym,
    TactileGymError,
    PyException,
    "Base class of every error raised by tactile_gym."
);

/// The project's exceptions below the base, in the order they are created.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A configuration value out of range, unknown or inconsistent (also a `ValueError`).
    Config,
    /// An action that cannot be used: NaN, wrong shape or length (also a `ValueError`).
    Action,
    /// A learned force model that cannot be loaded or run.
    Model,
    /// A call in the wrong state: `step()` before `reset()` or after the episode ended, or an env
    /// broken by an internal error (also a `RuntimeError`).
    State,
    /// Memory the config or the arguments ask for (envs, plate cells, camera pixels) that the
    /// system will not give (also a `MemoryError`).
    Memory,
}

impl Kind {
    pub const ALL: [Kind; 5] = [Kind::Config, Kind::Action, Kind::Model, Kind::State, Kind::Memory];

    pub fn name(self) -> &'static str {
        match self {
            Kind::Config => "ConfigError",
            Kind::Action => "ActionError",
            Kind::Model => "ModelError",
            Kind::State => "StateError",
            Kind::Memory => "OutOfMemoryError",
        }
    }

    fn doc(self) -> &'static str {
        match self {
            Kind::Config => "A configuration value is out of range, unknown or inconsistent; the message names it.",
            Kind::Action => "An action cannot be used (NaN, wrong shape or length); the env is left unchanged.",
            Kind::Model => "A learned force model (FFPM) cannot be loaded or run.",
            Kind::State => "A call in the wrong state, e.g. step() before reset() or after the episode ended.",
            Kind::Memory => "The memory a config or an argument asks for (envs, plate cells, camera pixels) is not available; nothing was built.",
        }
    }

    fn cell(self) -> &'static PyOnceLock<Py<PyType>> {
        static CELLS: [PyOnceLock<Py<PyType>>; Kind::ALL.len()] =
            [const { PyOnceLock::new() }; Kind::ALL.len()];
        &CELLS[self as usize]
    }

    /// The exception class, created on first use.
    pub fn type_object(self, py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
        let ty = self.cell().get_or_try_init(py, || -> PyResult<Py<PyType>> {
            let base = py.get_type::<TactileGymError>();
            let bases = match self {
                Kind::Config | Kind::Action => {
                    PyTuple::new(py, [base, py.get_type::<PyValueError>()])?
                }
                Kind::State => PyTuple::new(py, [base, py.get_type::<PyRuntimeError>()])?,
                Kind::Memory => PyTuple::new(py, [base, py.get_type::<PyMemoryError>()])?,
                Kind::Model => PyTuple::new(py, [base])?,
            };
            let ns = PyDict::new(py);
            ns.set_item("__module__", "tactile_gym")?;
            ns.set_item("__doc__", self.doc())?;
            let builtin_type = py.get_type::<PyType>();
            let made = builtin_type.call1((self.name(), bases, ns))?;
            Ok(made.cast_into::<PyType>()?.unbind())
        })?;
        Ok(ty.bind(py).clone())
    }

    /// A `PyErr` of this kind with `message`; falls back to the base class if the subclass
    /// cannot be built (it always can, short of a broken interpreter).
    pub fn err(self, message: impl Into<String>) -> PyErr {
        let message = message.into();
        Python::attach(|py| match self.type_object(py) {
            Ok(ty) => PyErr::from_type(ty, (message,)),
            Err(_) => TactileGymError::new_err(message),
        })
    }
}

/// A `ConfigError` whose message names the field as env_core's does, and whose `field`
/// attribute holds its dotted path.
pub fn config_error(field: &str, message: impl Into<String>) -> PyErr {
    let message = env_core::ConfigError::new(field, message).to_string();
    Python::attach(|py| {
        let made = (|| -> PyResult<PyErr> {
            let inst = Kind::Config.type_object(py)?.call1((message.clone(),))?;
            inst.setattr("field", field)?;
            Ok(PyErr::from_value(inst))
        })();
        made.unwrap_or_else(|e| e)
    })
}

/// Every `env_core` error, mapped to its Python class.
pub fn to_pyerr(e: EnvError) -> PyErr {
    match e {
        EnvError::Config(c) => config_error(&c.field, c.message),
        EnvError::InvalidAction(_) => Kind::Action.err(e.to_string()),
        EnvError::BufferShape { name: "actions", .. } => Kind::Action.err(e.to_string()),
        // Any other buffer is ours, not the caller's: a bug in the bindings.
        EnvError::BufferShape { .. } => TactileGymError::new_err(format!("internal error: {e}")),
        EnvError::NeedsReset => Kind::State.err(e.to_string()),
        EnvError::Estimator(_) => Kind::Model.err(e.to_string()),
        EnvError::OutOfMemory { .. } => Kind::Memory.err(e.to_string()),
    }
}

/// A wrapper that maps `EnvError` with `?` into a `PyErr`.
pub trait IntoPy<T> {
    fn py_err(self) -> PyResult<T>;
}

impl<T> IntoPy<T> for Result<T, EnvError> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(to_pyerr)
    }
}

impl<T> IntoPy<T> for Result<T, env_core::ConfigError> {
    fn py_err(self) -> PyResult<T> {
        self.map_err(|e| config_error(&e.field, e.message))
    }
}

/// Locks the state of a Python object that one thread at a time may use. A second thread that
/// calls it while a call is running (stepping releases the GIL) gets a `StateError` that says so,
/// instead of waiting or pyo3's bare "Already borrowed".
pub fn lock_state<'a, T>(state: &'a Mutex<T>, what: &str) -> PyResult<MutexGuard<'a, T>> {
    match state.try_lock() {
        Ok(guard) => Ok(guard),
        Err(TryLockError::WouldBlock) => Err(Kind::State.err(format!(
            "this {what} is in use by another thread: a {what} is not thread-safe; give each \
             thread its own (or serialise the calls with a lock)"
        ))),
        // `guard` catches panics before they unwind through the lock, and marks the object
        // broken itself; a poisoned lock would only repeat that.
        Err(TryLockError::Poisoned(p)) => Ok(p.into_inner()),
    }
}

/// Runs `f`, turning a Rust panic into a `TactileGymError` instead of pyo3's `PanicException`
/// (a `BaseException` that `except Exception` would not catch). `poisoned` is set, so that the
/// object refuses further use: a panic may have left its state half-updated.
pub fn guard<T>(poisoned: &mut bool, f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    if *poisoned {
        return Err(
            Kind::State.err("this env was broken by an earlier internal error; create a new one")
        );
    }
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(payload) => {
            *poisoned = true;
            Err(panic_error(payload))
        }
    }
}

/// Like `guard` for calls that hold no state that could be left broken.
pub fn guard_stateless<T>(f: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| Err(panic_error(payload)))
}

fn panic_error(payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic payload".to_owned());
    TactileGymError::new_err(format!("internal error (a Rust panic): {what}"))
}

/// Adds the exception classes to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("TactileGymError", py.get_type::<TactileGymError>())?;
    for kind in Kind::ALL {
        m.add(kind.name(), kind.type_object(py)?)?;
    }
    Ok(())
}
