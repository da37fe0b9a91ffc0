//! Opens ONNX sessions and checks at load time that their inputs and outputs fit the FFPM
//! I/O contract, with messages that say what was expected and what the file holds.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ort::session::Session;
use ort::value::{Outlet, PrimitiveTensorElementType, TensorElementType, TensorRef, ValueType};
use serde::{Deserialize, Serialize};

use crate::error::{FfpmError, Result};
use crate::runtime;

/// Session settings shared by every model this crate loads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelOptions {
    /// Threads ONNX Runtime uses inside one operator. `1` (the default) runs on the calling
    /// thread, which suits many envs stepping in parallel; `0` lets ONNX Runtime pick (one per
    /// core).
    pub intra_threads: usize,
    /// Compile the graph for batch 1 (ONNX Runtime's free-dimension override on the file's
    /// batch dimension, after the I/O contract was checked on the dynamic file). Static
    /// shapes let ONNX Runtime keep more of a CNN in its blocked NCHWc layout: with the
    /// exporter's `onnx_layout` rewrite, MobileNetV3's squeeze-excitation multiplies too. Such
    /// a session refuses every other batch size; the estimators set it for a single env.
    pub batch_of_one: bool,
    /// Lanes the streaming estimator splits a batch of frames over, each with its own encoder
    /// and head sessions, run side by side on scoped threads. `1` (the default) runs the
    /// batch on the calling thread. With one ONNX Runtime thread per lane this parallelises
    /// the batch with far less overhead than ONNX Runtime's own thread pool on these small
    /// kernels; ONNX Runtime's outputs do not depend on the batch size, so the estimates are
    /// the same bits (`tests/estimators.rs`).
    pub lanes: usize,
}

impl Default for ModelOptions {
    fn default() -> Self {
        Self { intra_threads: 1, batch_of_one: false, lanes: 1 }
    }
}

impl ModelOptions {
    /// These options for an estimator of `n_envs` envs: `batch_of_one` is turned on for one
    /// env, and there are at most `n_envs` lanes.
    pub fn for_envs(&self, n_envs: usize) -> Self {
        Self {
            batch_of_one: self.batch_of_one || n_envs == 1,
            lanes: self.lanes.clamp(1, n_envs.max(1)),
            ..*self
        }
    }
}

/// One dimension of an expected tensor.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Dim {
    /// The batch dimension: must be dynamic in the file.
    Batch,
    /// A dimension that must have exactly this size (an output may leave it dynamic; it is
    /// then checked at run time).
    Fixed(usize),
    /// A size the file chooses (T, H, W, D): static and positive in an input; in an output it
    /// must match the input's value, or be dynamic and is then checked at run time.
    Sym(&'static str),
}

/// The expected name, shape and element type of one input or output.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TensorSpec {
    pub name: &'static str,
    pub dims: &'static [Dim],
    pub ty: TensorElementType,
}

/// Values of [`Dim::Sym`] dimensions read from a file, e.g. `[("T", 4), ("H", 64)]`.
#[derive(Debug, Default, Clone)]
pub(crate) struct Bound(Vec<(&'static str, usize)>);

impl Bound {
    pub fn get(&self, name: &str) -> Option<usize> {
        self.0.iter().find(|(n, _)| *n == name).map(|&(_, v)| v)
    }

    /// The value of a symbol every successful [`check_io`] has bound.
    pub fn require(&self, path: &Path, name: &str) -> Result<usize> {
        self.get(name)
            .ok_or_else(|| FfpmError::model(path, format!("dimension {name} is not fixed")))
    }

    /// [`require`](Self::require) for several symbols, in order.
    pub fn require_all<const N: usize>(&self, path: &Path, names: [&str; N]) -> Result<[usize; N]> {
        let mut values = [0; N];
        for (value, name) in values.iter_mut().zip(names) {
            *value = self.require(path, name)?;
        }
        Ok(values)
    }
}

/// Opens `path`, checks it against the contract (see [`check_io`]) and, with
/// `opts.batch_of_one`, opens it again with its batch dimension fixed to 1.
fn open_checked(
    path: &Path,
    opts: &ModelOptions,
    inputs: &[TensorSpec],
    outputs: &[TensorSpec],
) -> Result<(Session, Bound)> {
    let session = open_session(path, opts, None)?;
    let bound = check_io(path, &session, inputs, outputs)?;
    if !opts.batch_of_one {
        return Ok((session, bound));
    }
    // The contract guarantees a dynamic batch; a file that left it unnamed keeps it dynamic.
    let symbol = session.inputs().first().and_then(|i| match i.dtype() {
        ValueType::Tensor { dimension_symbols, .. } => {
            dimension_symbols.first().filter(|s| !s.is_empty()).cloned()
        }
        _ => None,
    });
    match symbol {
        Some(symbol) => Ok((open_session(path, opts, Some(&symbol))?, bound)),
        None => Ok((session, bound)),
    }
}

/// What every loaded model file (the full model, the encoder, the head) tells about itself.
pub trait LoadedModel {
    /// The checked session behind the model.
    fn session(&self) -> &CheckedSession;

    /// The file this model was loaded from.
    fn path(&self) -> &Path {
        self.session().path()
    }

    /// Whether the session was compiled for batch 1 ([`ModelOptions::batch_of_one`]).
    fn batch_of_one(&self) -> bool {
        self.session().batch_of_one()
    }
}

/// Implements [`LoadedModel`] for types that keep their session in a `session` field.
macro_rules! impl_loaded_model {
    ($($model:ty),+) => {$(
        impl $crate::contract::LoadedModel for $model {
            fn session(&self) -> &$crate::contract::CheckedSession {
                &self.session
            }
        }
    )+};
}
pub(crate) use impl_loaded_model;

/// A session checked against its contract, with what every model type needs to run it: one
/// copy of the open, the batch check and the length checks for the full model, the encoder and
/// the head.
#[derive(Debug)]
pub struct CheckedSession {
    session: Session,
    path: PathBuf,
    batch_of_one: bool,
}

impl CheckedSession {
    /// Opens `path` with [`open_checked`] and reads the fixed sizes `dims` names (e.g. `["T",
    /// "H", "W"]`), in that order.
    pub(crate) fn open<const N: usize>(
        path: &Path,
        opts: &ModelOptions,
        (inputs, outputs): (&[TensorSpec], &[TensorSpec]),
        dims: [&str; N],
    ) -> Result<(Self, [usize; N])> {
        let (session, bound) = open_checked(path, opts, inputs, outputs)?;
        let sizes = bound.require_all(path, dims)?;
        Ok((Self { session, path: path.to_path_buf(), batch_of_one: opts.batch_of_one }, sizes))
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the session was compiled for batch 1 ([`ModelOptions::batch_of_one`]).
    pub fn batch_of_one(&self) -> bool {
        self.batch_of_one
    }

    /// Runs the session on `data` of shape `shape` (batch first) into `out` of shape
    /// `out_shape`, after checking both lengths (`what` names the input in the error) and the
    /// batch against `batch_of_one`.
    pub(crate) fn run<T>(
        &mut self,
        output: &str,
        what: &str,
        (shape, data): (&[usize], &[T]),
        (out_shape, out): (&[usize], &mut [f32]),
    ) -> Result<()>
    where
        T: PrimitiveTensorElementType + std::fmt::Debug + Clone + 'static,
    {
        let batch = shape.first().copied().unwrap_or(0);
        let (want_in, want_out) = (shape.iter().product(), out_shape.iter().product());
        if batch == 0 || data.len() != want_in || out.len() != want_out {
            return Err(FfpmError::shape(
                format!("{want_in} {what} and {want_out} outputs for batch {batch}"),
                format!("{} {what} and {} outputs", data.len(), out.len()),
            ));
        }
        if self.batch_of_one && batch != 1 {
            return Err(FfpmError::shape(
                format!("batch 1 (`{}` was loaded with batch_of_one)", self.path.display()),
                format!("batch {batch}"),
            ));
        }
        run_one(&mut self.session, &self.path, output, shape, data, out_shape, out)
    }
}

/// Opens `path` as an ONNX Runtime session, with the dimension named `batch_symbol` fixed to
/// 1 if given; missing, empty and unparsable files are [`FfpmError::Model`] errors.
fn open_session(path: &Path, opts: &ModelOptions, batch_symbol: Option<&str>) -> Result<Session> {
    let meta = std::fs::metadata(path)
        .map_err(|e| FfpmError::model(path, format!("cannot open the file: {e}")))?;
    if !meta.is_file() {
        return Err(FfpmError::model(path, "not a regular file"));
    }
    if meta.len() == 0 {
        return Err(FfpmError::model(path, "the file is empty"));
    }
    let env = runtime::environment()?;
    let load_err =
        |e: String| FfpmError::model(path, format!("ONNX Runtime could not load it: {e}"));
    let mut builder = Session::builder(env)
        .map_err(|e| load_err(e.to_string()))?
        .with_intra_threads(opts.intra_threads)
        .map_err(|e| load_err(e.to_string()))?
        // Idle ONNX Runtime workers must not spin between calls: the env's physics runs on
        // the same cores in between.
        .with_intra_op_spinning(false)
        .map_err(|e| load_err(e.to_string()))?;
    if let Some(symbol) = batch_symbol {
        builder =
            builder.with_dimension_override(symbol, 1).map_err(|e| load_err(e.to_string()))?;
    }
    builder.commit_from_file(path).map_err(|e| load_err(e.to_string()))
}

/// Checks that the session has exactly the given inputs and outputs, in order, and returns
/// the sizes the file fixes for the symbolic dimensions.
pub(crate) fn check_io(
    path: &Path,
    session: &Session,
    inputs: &[TensorSpec],
    outputs: &[TensorSpec],
) -> Result<Bound> {
    let mut bound = Bound::default();
    check_side(path, "input", session.inputs(), inputs, &mut bound)?;
    check_side(path, "output", session.outputs(), outputs, &mut bound)?;
    Ok(bound)
}

fn check_side(
    path: &Path,
    role: &str,
    got: &[Outlet],
    want: &[TensorSpec],
    bound: &mut Bound,
) -> Result<()> {
    if got.len() != want.len() {
        let expected: Vec<String> = want.iter().map(|s| describe_spec(s, bound)).collect();
        let actual: Vec<String> = got.iter().map(describe_outlet).collect();
        return Err(FfpmError::model(
            path,
            format!(
                "expected {role}s {}, file has {} {role}s: {}",
                expected.join(", "),
                got.len(),
                actual.join(", ")
            ),
        ));
    }
    for (outlet, spec) in got.iter().zip(want) {
        if !fits(outlet, spec, role == "input", bound) {
            let static_batch = matches!(spec.dims.first(), Some(Dim::Batch))
                && matches!(outlet.dtype(), ValueType::Tensor { shape, .. } if shape.first().is_some_and(|&d| d >= 0));
            let hint = if static_batch { " (the batch dimension must be dynamic)" } else { "" };
            return Err(FfpmError::model(
                path,
                format!(
                    "expected {role} {}, file has {}{hint}",
                    describe_spec(spec, bound),
                    describe_outlet(outlet)
                ),
            ));
        }
    }
    Ok(())
}

/// Whether `outlet` fits `spec`; binds new symbols into `bound` as it goes.
fn fits(outlet: &Outlet, spec: &TensorSpec, is_input: bool, bound: &mut Bound) -> bool {
    let ValueType::Tensor { ty, shape, .. } = outlet.dtype() else {
        return false;
    };
    if outlet.name() != spec.name || *ty != spec.ty || shape.len() != spec.dims.len() {
        return false;
    }
    let mut new = Vec::new();
    for (&d, want) in shape.iter().zip(spec.dims) {
        let ok = match *want {
            Dim::Batch => d < 0,
            Dim::Fixed(n) => match usize::try_from(d) {
                Ok(d) => d == n,
                Err(_) => !is_input,
            },
            Dim::Sym(name) => match (bound.get(name), usize::try_from(d)) {
                (Some(v), Ok(d)) => d == v,
                (Some(_), Err(_)) => !is_input,
                (None, Ok(d)) if d > 0 => {
                    new.push((name, d));
                    true
                }
                (None, _) => false,
            },
        };
        if !ok {
            return false;
        }
    }
    bound.0.extend(new);
    true
}

fn describe_spec(spec: &TensorSpec, bound: &Bound) -> String {
    let dims: Vec<String> = spec
        .dims
        .iter()
        .map(|d| match *d {
            Dim::Batch => "batch".to_string(),
            Dim::Fixed(n) => n.to_string(),
            Dim::Sym(name) => match bound.get(name) {
                Some(v) => format!("{name}={v}"),
                None => name.to_string(),
            },
        })
        .collect();
    format!("`{}` [{}] {}", spec.name, dims.join(", "), type_name(spec.ty))
}

/// How a file's input or output reads in an error message, e.g. `` `frames` [batch, 3, 64, 64] float32``.
pub(crate) fn describe_outlet(outlet: &Outlet) -> String {
    let mut s = format!("`{}` ", outlet.name());
    match outlet.dtype() {
        ValueType::Tensor { ty, shape, dimension_symbols } => {
            let dims: Vec<String> = shape
                .iter()
                .enumerate()
                .map(|(i, &d)| match dimension_symbols.get(i) {
                    _ if d >= 0 => d.to_string(),
                    Some(sym) if !sym.is_empty() => sym.clone(),
                    _ => "?".to_string(),
                })
                .collect();
            let _ = write!(s, "[{}] {}", dims.join(", "), type_name(*ty));
        }
        other => {
            let _ = write!(s, "of non-tensor type {other}");
        }
    }
    s
}

fn type_name(ty: TensorElementType) -> String {
    match ty {
        TensorElementType::Float32 => "float32".into(),
        TensorElementType::Float64 => "float64".into(),
        TensorElementType::Float16 => "float16".into(),
        TensorElementType::Uint8 => "uint8".into(),
        TensorElementType::Int8 => "int8".into(),
        TensorElementType::Int32 => "int32".into(),
        TensorElementType::Int64 => "int64".into(),
        other => other.to_string(),
    }
}

/// Runs a one-input, one-output session on `data` of shape `shape` and copies the float32
/// output, which must have shape `out_shape`, into `out`. Besides what ONNX Runtime allocates
/// for its output, nothing is allocated.
fn run_one<T>(
    session: &mut Session,
    path: &Path,
    output: &str,
    shape: &[usize],
    data: &[T],
    out_shape: &[usize],
    out: &mut [f32],
) -> Result<()>
where
    T: PrimitiveTensorElementType + std::fmt::Debug + Clone + 'static,
{
    let run_err = |e: ort::Error| FfpmError::model(path, format!("inference failed: {e}"));
    let input = TensorRef::from_array_view((shape, data)).map_err(run_err)?;
    let outputs = session.run(ort::inputs![input]).map_err(run_err)?;
    let value = outputs
        .get(output)
        .ok_or_else(|| FfpmError::model(path, format!("the run returned no output `{output}`")))?;
    let (got, values) = value.try_extract_tensor::<f32>().map_err(run_err)?;
    let same = got.len() == out_shape.len()
        && got.iter().zip(out_shape).all(|(&g, &w)| usize::try_from(g).is_ok_and(|g| g == w));
    if !same || values.len() != out.len() {
        return Err(FfpmError::shape(
            format!("output `{output}` {out_shape:?}"),
            format!("{:?}", &got[..]),
        ));
    }
    out.copy_from_slice(values);
    Ok(())
}
