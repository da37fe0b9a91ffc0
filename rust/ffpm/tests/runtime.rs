//! Runtime loading: bad paths are errors, never panics; loading is idempotent per path.
//! One test function, because the order of calls matters within one process.

mod common;

use std::path::Path;

use ffpm::{init_runtime, FfpmError, FfpmModel, ModelOptions};

#[test]
fn runtime_loading_sequence() {
    // A model cannot be loaded before the runtime (unless the env var names one).
    if ffpm::find_runtime_from_env().is_none() {
        let err = FfpmModel::load(common::fixture("ffpm_t4.onnx"), &ModelOptions::default())
            .expect_err("should be refused");
        assert!(matches!(err, FfpmError::Runtime { .. }), "{err}");
        assert!(err.to_string().contains("init_runtime"), "{err}");
    }

    let missing = Path::new("/nonexistent/libonnxruntime.so.1.32.0");
    let err = init_runtime(missing).expect_err("should be refused");
    assert!(matches!(&err, FfpmError::Runtime { path, .. } if path == missing), "{err}");
    assert!(err.to_string().contains("/nonexistent/libonnxruntime.so.1.32.0"), "{err}");
    println!("missing library: {err}");

    let not_a_library = Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml");
    let err = init_runtime(&not_a_library).expect_err("should be refused");
    assert!(matches!(err, FfpmError::Runtime { .. }), "{err}");
    println!("not a library: {err}");

    let Some(good) = common::find_runtime() else {
        eprintln!("SKIP: no ONNX Runtime library found; the error paths above were still tested");
        return;
    };
    init_runtime(&good).expect("load the real runtime after failed attempts");
    init_runtime(&good).expect("second call with the same path is Ok");
    assert_eq!(ffpm::runtime_path(), std::fs::canonicalize(&good).ok());

    let err = init_runtime(missing).expect_err("should be refused");
    assert!(err.to_string().contains("already loaded"), "{err}");

    let model = FfpmModel::load(common::fixture("ffpm_t4.onnx"), &ModelOptions::default())
        .expect("load after init");
    assert_eq!(model.frames(), 4);
}
