//! Loads the ONNX Runtime shared library once per process and owns the one ort environment.
//!
//! ort is built with `load-dynamic`: nothing is linked at build time and the library is opened
//! at run time, normally the `libonnxruntime.so.<version>` shipped inside the PyPI
//! `onnxruntime` wheel (`<site-packages>/onnxruntime/capi/`). ort rc.15 needs ONNX Runtime
//! 1.31 or newer.
//!
//! * [`init_runtime`] loads it from an explicit path. Calling it again with the same path is a
//!   no-op; a different path is an error, because a process can hold only one runtime and one
//!   ort environment.
//! * [`find_runtime_from_env`] reads [`ORT_LIB_ENV`] (`TACTILE_GYM_ORT_LIB`). Loading a model
//!   before [`init_runtime`] was called falls back to that variable.
//!
//! `ORT_DYLIB_PATH` is deliberately not used: ort turns a bad path there into a panic at the
//! first ort call, whereas [`ort::init_from`] returns an error.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock, PoisonError};

use ort::environment::Environment;

use crate::error::{FfpmError, Result};

/// Environment variable holding the path of the ONNX Runtime shared library, e.g.
/// `…/site-packages/onnxruntime/capi/libonnxruntime.so.1.32.0`.
pub const ORT_LIB_ENV: &str = "TACTILE_GYM_ORT_LIB";

/// The library ort has opened, once it has opened one (ort keeps it for the process lifetime
/// even if building the environment afterwards fails).
static LOADED_LIB: Mutex<Option<PathBuf>> = Mutex::new(None);
static ENVIRONMENT: OnceLock<Environment> = OnceLock::new();

/// Loads ONNX Runtime from `lib_path` and creates the process's ort environment.
///
/// Idempotent for the same path. Returns [`FfpmError::Runtime`] naming the path if the file
/// cannot be opened, is not ONNX Runtime, is too old for ort, or if another library was loaded
/// before.
pub fn init_runtime(lib_path: &Path) -> Result<()> {
    let mut loaded = LOADED_LIB.lock().unwrap_or_else(PoisonError::into_inner);
    // An existing path is made absolute so that ort does not resolve it against the executable's
    // folder and so that two spellings of one file compare equal.
    let path = std::fs::canonicalize(lib_path).unwrap_or_else(|_| lib_path.to_path_buf());
    if let Some(prev) = loaded.as_ref() {
        if *prev != path {
            return Err(runtime_err(
                lib_path,
                format!(
                    "ONNX Runtime is already loaded from `{}`; one process holds one runtime",
                    prev.display()
                ),
            ));
        }
        if ENVIRONMENT.get().is_some() {
            return Ok(());
        }
    }
    let built =
        catch_unwind(AssertUnwindSafe(|| -> Result<Environment> {
            let builder = ort::init_from(&path).map_err(|e| {
                let hint = if path.exists() { "" } else { "the file does not exist; " };
                runtime_err(lib_path, format!("{hint}{e}"))
            })?;
            *loaded = Some(path.clone());
            builder.with_name("tactile_gym_ffpm").with_telemetry(false).build().map_err(|e| {
                runtime_err(lib_path, format!("creating the ort environment failed: {e}"))
            })
        }));
    let env = match built {
        Ok(result) => result?,
        Err(_) => return Err(runtime_err(lib_path, "ort panicked while loading the library")),
    };
    // Only this function sets ENVIRONMENT, under the LOADED_LIB lock, so it is still empty.
    let _ = ENVIRONMENT.set(env);
    Ok(())
}

/// The ONNX Runtime library named by [`ORT_LIB_ENV`], if the variable is set and not empty.
/// The path is not checked here; [`init_runtime`] does that.
pub fn find_runtime_from_env() -> Option<PathBuf> {
    std::env::var_os(ORT_LIB_ENV).filter(|v| !v.is_empty()).map(PathBuf::from)
}

/// The library this process loaded, if any.
pub fn runtime_path() -> Option<PathBuf> {
    LOADED_LIB.lock().unwrap_or_else(PoisonError::into_inner).clone()
}

/// The ort environment, initialising it from [`ORT_LIB_ENV`] if [`init_runtime`] was not
/// called. Every ort call in this crate goes through here first: an ort call before the
/// library is loaded would make ort fall back to `ORT_DYLIB_PATH` and panic.
pub(crate) fn environment() -> Result<&'static Environment> {
    if let Some(env) = ENVIRONMENT.get() {
        return Ok(env);
    }
    match find_runtime_from_env() {
        Some(path) => init_runtime(&path)?,
        None => {
            return Err(FfpmError::Runtime {
                path: PathBuf::new(),
                reason: format!(
                    "ONNX Runtime is not loaded: call ffpm::init_runtime(path) or set {ORT_LIB_ENV} \
                     to libonnxruntime.so.<version> (e.g. from the onnxruntime wheel's capi/ folder)"
                ),
            })
        }
    }
    ENVIRONMENT
        .get()
        .ok_or_else(|| runtime_err(Path::new(""), "the ort environment was not created"))
}

fn runtime_err(path: &Path, reason: impl Into<String>) -> FfpmError {
    FfpmError::Runtime { path: path.to_path_buf(), reason: reason.into() }
}
