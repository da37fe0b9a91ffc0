//! FFPM force estimation for tactile_gym: ONNX inference through ort, per-env frame stacks,
//! a streaming form that encodes each frame once, and EWRC correction (paper Sec. III).
//!
//! Pure Rust, no Python: the bindings crate wraps it. Data flow: camera frames →
//! [`FrameStack`] → [`FfpmModel`] (via [`BatchEstimator`]) or [`FrameEncoder`] +
//! [`TemporalHead`] (via [`StreamingEstimator`]) → F_p → [`Ewrc`] → F_c and the P-step
//! prediction for the controller.
//!
//! # Runtime
//!
//! ONNX Runtime is loaded at run time from a shared library: call [`init_runtime`] with the
//! path of `libonnxruntime.so.<version>` (the `onnxruntime` wheel ships it in
//! `onnxruntime/capi/`), or set `TACTILE_GYM_ORT_LIB` ([`ORT_LIB_ENV`]) and loading a model
//! initialises from it. One runtime and one ort environment per process.
//!
//! # File naming and I/O contract
//!
//! Frames are CHW uint8 RGB (0 … 255); any normalisation happens **inside** the graph. Forces
//! are float32 newtons. `batch` must be a dynamic dimension; T, H, W, D must be fixed in the
//! file. Each file has exactly the one input and one output listed, with these names; a model
//! that differs is refused at load with a message saying what was expected and what it holds.
//!
//! | file | input | output |
//! |---|---|---|
//! | `models/ffpm_t4.onnx` (full) | `frames` [batch, T, 3, H, W] uint8, oldest frame first | `force_n` [batch, T, 3] float32 |
//! | `models/ffpm_t4.encoder.onnx` | `frame_pair` [batch, 2, 3, H, W] uint8: `[:, 0]` current frame, `[:, 1]` previous frame | `features` [batch, D] float32 |
//! | `models/ffpm_t4.head.onnx` | `features` [batch, T, D] float32, oldest frame first | `force_n` [batch, T, 3] float32 |
//!
//! The streaming parts of `X.onnx` are `X.encoder.onnx` and `X.head.onnx` in the same folder
//! ([`StreamingPaths::for_model`]). The estimators use the **last** time step of `force_n`,
//! the force at the newest frame.
//!
//! What the exporter must guarantee for the two forms to agree (tested to 1e-5 N):
//!
//! 1. `full(frames) == head(stack_t(encoder([frames[:, t], frames[:, t-1]])))` with frame 0
//!    paired with itself, i.e. the full model is the encoder on each (frame t, frame t − 1)
//!    pair followed by the head. The encoder sees one pair only (CNN on the current frame,
//!    difference branch on |current − previous|); everything that mixes time steps (temporal
//!    attention, fusion, LSTM) is in the head.
//! 2. The head implements Eq. 1's start case itself: it replaces the difference-branch
//!    features of slot 0 by those of slot 1 (Δ₀ = |i₂ − i₁|), so its output does not depend on
//!    what slot 0 was paired with. The streaming form pairs slot 0 with the real previous
//!    frame, the full model with itself. (For T = 1, Eq. 1 sets Δ₀ = 0: such a head must
//!    substitute the encoder's features of a zero difference image, a constant.)
//!
//! `tests/fixtures/ffpm/make_models.py` builds tiny models that follow this contract.
//!
//! # One env: batch-1 sessions
//!
//! An estimator for one env never runs a batch other than 1, so it compiles its sessions for
//! batch 1 ([`ModelOptions::batch_of_one`], set by [`ModelOptions::for_envs`]): the contract is
//! checked on the dynamic file, then the file is opened again with ONNX Runtime's
//! free-dimension override on its batch dimension. With static shapes ONNX Runtime keeps more
//! of the CNN in its blocked NCHWc layout (the exporter's `onnx_layout` rewrite makes the
//! squeeze-excitation multiplies eligible), which is what the single-env latency benchmark
//! measures. Results equal those of a batched session (tested).
//!
//! # Start-up
//!
//! With fewer than T frames since a reset, stacks are padded at the front with the oldest
//! frame, so padded difference images are zero ([`frame_stack`] docs).

pub mod contract;
pub mod error;
pub mod estimator;
pub mod ewrc;
pub mod frame_stack;
pub mod model;
pub mod observer;
pub mod runtime;
pub mod streaming;

pub use contract::{LoadedModel, ModelOptions};
pub use error::{FfpmError, Result};
pub use estimator::{BatchEstimator, ForceEstimator};
pub use ewrc::{correct_frames, observe_rows, ControlRateEwrc, Ewrc, EwrcConfig};
pub use frame_stack::FrameStack;
pub use model::{FfpmModel, FORCE_OUTPUT, FRAMES_INPUT};
pub use observer::{Correction, ForceObserver};
pub use runtime::{find_runtime_from_env, init_runtime, runtime_path, ORT_LIB_ENV};
pub use streaming::{
    FrameEncoder, StreamingEstimator, StreamingPaths, TemporalHead, FEATURES, FRAME_PAIR_INPUT,
};
