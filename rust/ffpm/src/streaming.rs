//! Streaming FFPM: the per-frame encoder runs once per new frame, its features are cached in
//! a per-env ring of T, and only the temporal head sees the whole window.
//!
//! The full model's per-frame work (the CNN branch on frame t and the difference branch on
//! |i_t − i_{t−1}|) depends on one frame pair, so a model exported in two parts gives the same
//! forces for about 1/T of the encoder work. The contract of the two files is in the crate
//! docs ("File naming and I/O contract"). How start-up and Eq. 1 carry over:
//!
//! * The first frame after a reset is encoded paired with itself (a zero difference image),
//!   and the feature ring pads with its oldest entry exactly as [`FrameStack`] pads frames, so
//!   the ring always equals the encoder applied to the full model's padded stack.
//! * Later frames are paired with the env's previous frame. The oldest slot of a full window
//!   therefore carries |i₀ − i₋₁| where the full model has no i₋₁; Eq. 1 replaces Δ₀ by
//!   |i₁ − i₀| anyway, and the head does that replacement itself, so its output does not depend
//!   on slot 0's pair partner. This is a requirement on exported heads.

use std::path::{Path, PathBuf};

use ort::value::TensorElementType;

use crate::contract::{
    impl_loaded_model, CheckedSession, Dim, LoadedModel, ModelOptions, TensorSpec,
};
use crate::error::{FfpmError, Result};
use crate::estimator::{check_env, keep_last_steps, to_f64, ForceEstimator, TickCheck};
use crate::frame_stack::FrameStack;
use crate::model::FORCE_OUTPUT;

/// Input name of the encoder: the current and the previous frame.
pub const FRAME_PAIR_INPUT: &str = "frame_pair";
/// Output name of the encoder and input name of the head.
pub const FEATURES: &str = "features";

const PAIR_SPEC: TensorSpec = TensorSpec {
    name: FRAME_PAIR_INPUT,
    dims: &[Dim::Batch, Dim::Fixed(2), Dim::Fixed(3), Dim::Sym("H"), Dim::Sym("W")],
    ty: TensorElementType::Uint8,
};
const FEATURES_OUT_SPEC: TensorSpec = TensorSpec {
    name: FEATURES,
    dims: &[Dim::Batch, Dim::Sym("D")],
    ty: TensorElementType::Float32,
};
const FEATURES_IN_SPEC: TensorSpec = TensorSpec {
    name: FEATURES,
    dims: &[Dim::Batch, Dim::Sym("T"), Dim::Sym("D")],
    ty: TensorElementType::Float32,
};
const FORCE_SPEC: TensorSpec = TensorSpec {
    name: FORCE_OUTPUT,
    dims: &[Dim::Batch, Dim::Sym("T"), Dim::Fixed(3)],
    ty: TensorElementType::Float32,
};

/// The two files of the streaming form of a full model: for `models/ffpm_t4.onnx` they are
/// `models/ffpm_t4.encoder.onnx` and `models/ffpm_t4.head.onnx`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StreamingPaths {
    pub encoder: PathBuf,
    pub head: PathBuf,
}

impl StreamingPaths {
    /// Derives the part files from the full model's path by replacing a final `.onnx` with
    /// `.encoder.onnx` / `.head.onnx` (or appending those if the name has no `.onnx`).
    pub fn for_model(model: impl AsRef<Path>) -> Self {
        let model = model.as_ref();
        let stem = match model.extension() {
            Some(ext) if ext == "onnx" => model.with_extension(""),
            _ => model.to_path_buf(),
        };
        let with = |suffix: &str| {
            let mut s = stem.clone().into_os_string();
            s.push(suffix);
            PathBuf::from(s)
        };
        Self { encoder: with(".encoder.onnx"), head: with(".head.onnx") }
    }
}

/// The per-frame encoder: `frame_pair` [batch, 2, 3, H, W] uint8 (current, previous) →
/// `features` [batch, D] float32.
#[derive(Debug)]
pub struct FrameEncoder {
    session: CheckedSession,
    height: usize,
    width: usize,
    features: usize,
}

impl FrameEncoder {
    /// Opens and checks an encoder file; see [`ModelOptions`] for `opts`.
    pub fn load(path: impl AsRef<Path>, opts: &ModelOptions) -> Result<Self> {
        let contract = (&[PAIR_SPEC][..], &[FEATURES_OUT_SPEC][..]);
        let (session, [height, width, features]) =
            CheckedSession::open(path.as_ref(), opts, contract, ["H", "W", "D"])?;
        Ok(Self { session, height, width, features })
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn width(&self) -> usize {
        self.width
    }

    /// D, the feature width per frame.
    pub fn features(&self) -> usize {
        self.features
    }

    /// Encodes `batch` pairs (each: current CHW frame, then previous) into `out` [batch, D].
    pub fn run_into(&mut self, pairs: &[u8], batch: usize, out: &mut [f32]) -> Result<()> {
        let shape = [batch, 2, 3, self.height, self.width];
        let out_shape = [batch, self.features];
        self.session.run(FEATURES, "pair bytes", (&shape, pairs), (&out_shape, out))
    }
}

/// The temporal head: `features` [batch, T, D] float32 → `force_n` [batch, T, 3] float32.
#[derive(Debug)]
pub struct TemporalHead {
    session: CheckedSession,
    frames: usize,
    features: usize,
}

impl TemporalHead {
    pub fn load(path: impl AsRef<Path>, opts: &ModelOptions) -> Result<Self> {
        let contract = (&[FEATURES_IN_SPEC][..], &[FORCE_SPEC][..]);
        let (session, [frames, features]) =
            CheckedSession::open(path.as_ref(), opts, contract, ["T", "D"])?;
        Ok(Self { session, frames, features })
    }

    /// T, the window length.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// D, the feature width per frame.
    pub fn features(&self) -> usize {
        self.features
    }

    /// Forces `out` [batch, T, 3] for `features` [batch, T, D], oldest frame first.
    pub fn run_into(&mut self, features: &[f32], batch: usize, out: &mut [f32]) -> Result<()> {
        let shape = [batch, self.frames, self.features];
        let out_shape = [batch, self.frames, 3];
        self.session.run(FORCE_OUTPUT, "features", (&shape, features), (&out_shape, out))
    }
}

/// One encoder and one head session; a batch is split over several of them (`lanes`).
#[derive(Debug)]
struct Lane {
    encoder: FrameEncoder,
    head: TemporalHead,
}

/// N envs' cached feature windows and the sessions that run them: lane 0's encoder and head,
/// and as many more pairs as [`ModelOptions::lanes`] asks for.
#[derive(Debug)]
pub struct StreamingEstimator {
    lanes: Vec<Lane>,
    /// Each env's last frame, the partner of its next frame.
    prev: Vec<FrameStack<u8>>,
    rings: Vec<FrameStack<f32>>,
    estimates: Vec<Option<[f32; 3]>>,
    check: TickCheck,
    pairs: Vec<u8>,
    feats: Vec<f32>,
    window: Vec<f32>,
    output: Vec<f32>,
}

impl StreamingEstimator {
    /// Loads the streaming parts of the full model `model` by the naming convention of
    /// [`StreamingPaths::for_model`]; the full model file itself is not opened.
    pub fn load(model: impl AsRef<Path>, n_envs: usize, opts: &ModelOptions) -> Result<Self> {
        let paths = StreamingPaths::for_model(model);
        Self::load_parts(&paths.encoder, &paths.head, n_envs, opts)
    }

    /// Loads an encoder and a head from explicit paths.
    pub fn load_parts(
        encoder: &Path,
        head: &Path,
        n_envs: usize,
        opts: &ModelOptions,
    ) -> Result<Self> {
        if n_envs == 0 {
            return Err(FfpmError::config("n_envs", "needs at least 1 env"));
        }
        let opts = opts.for_envs(n_envs);
        let mut est = Self::new(
            FrameEncoder::load(encoder, &opts)?,
            TemporalHead::load(head, &opts)?,
            n_envs,
        )?;
        for _ in 1..opts.lanes {
            est.lanes.push(Lane {
                encoder: FrameEncoder::load(encoder, &opts)?,
                head: TemporalHead::load(head, &opts)?,
            });
        }
        Ok(est)
    }

    /// Joins a loaded encoder and head; their feature widths D must agree.
    pub fn new(encoder: FrameEncoder, head: TemporalHead, n_envs: usize) -> Result<Self> {
        if encoder.features() != head.features() {
            return Err(FfpmError::model(
                head.path(),
                format!(
                    "head input `{FEATURES}` has D = {} but the encoder `{}` outputs D = {}",
                    head.features(),
                    encoder.path().display(),
                    encoder.features()
                ),
            ));
        }
        if n_envs == 0 {
            return Err(FfpmError::config("n_envs", "needs at least 1 env"));
        }
        if n_envs > 1 && (encoder.batch_of_one() || head.batch_of_one()) {
            return Err(FfpmError::config(
                "n_envs",
                format!("{n_envs} envs need batched sessions; these parts were loaded with batch_of_one"),
            ));
        }
        let (t, d) = (head.frames(), head.features());
        let frame_len = 3 * encoder.height() * encoder.width();
        Ok(Self {
            prev: (0..n_envs).map(|_| FrameStack::new(1, frame_len)).collect::<Result<_>>()?,
            rings: (0..n_envs).map(|_| FrameStack::new(t, d)).collect::<Result<_>>()?,
            estimates: vec![None; n_envs],
            check: TickCheck::new(n_envs),
            pairs: vec![0; n_envs * 2 * frame_len],
            feats: vec![0.0; n_envs * d],
            window: vec![0.0; n_envs * t * d],
            output: vec![0.0; n_envs * t * 3],
            lanes: vec![Lane { encoder, head }],
        })
    }

    pub fn encoder(&self) -> &FrameEncoder {
        &self.lanes[0].encoder
    }

    pub fn head(&self) -> &TemporalHead {
        &self.lanes[0].head
    }

    /// T, the window length.
    pub fn frames(&self) -> usize {
        self.head().frames()
    }

    /// How many lanes a batch is split over.
    pub fn lanes(&self) -> usize {
        self.lanes.len()
    }
}

/// What a lane's thread that panicked (inside ONNX Runtime) reports.
const PANICKED: &str = "an FFPM inference thread panicked (threads = 1 runs on the calling thread)";

/// Runs `run(lane, input, batch, output)` on consecutive slices of `n` items, one slice per
/// lane (`in_len` / `out_len` values per item): lane 0 on this thread, the others on scoped
/// threads (none is kept between calls, so nothing breaks across a `fork`). The first error
/// is returned.
fn on_lanes<I: Sync, O: Send>(
    lanes: &mut [Lane],
    n: usize,
    (input, in_len): (&[I], usize),
    (output, out_len): (&mut [O], usize),
    run: impl Fn(&mut Lane, &[I], usize, &mut [O]) -> Result<()> + Sync,
) -> Result<()> {
    let per_lane = n.div_ceil(lanes.len()).max(1);
    let mut work = lanes
        .iter_mut()
        .zip(input[..n * in_len].chunks(per_lane * in_len))
        .zip(output[..n * out_len].chunks_mut(per_lane * out_len));
    let Some(((first, first_in), first_out)) = work.next() else {
        return Ok(());
    };
    let run = &run;
    std::thread::scope(|scope| {
        let others: Vec<_> = work
            .map(|((lane, i), o)| scope.spawn(move || run(lane, i, i.len() / in_len, o)))
            .collect();
        let mut result = run(first, first_in, first_in.len() / in_len, first_out);
        for handle in others {
            let lane_result =
                handle.join().unwrap_or_else(|_| Err(FfpmError::config("lanes", PANICKED)));
            result = result.and(lane_result);
        }
        result
    })
}

impl ForceEstimator for StreamingEstimator {
    fn num_envs(&self) -> usize {
        self.rings.len()
    }

    fn frame_len(&self) -> usize {
        3 * self.encoder().height() * self.encoder().width()
    }

    fn on_frames(&mut self, env_ids: &[usize], frames: &[u8]) -> Result<()> {
        let frame_len = self.frame_len();
        self.check.check(env_ids, frames, frame_len)?;
        if env_ids.is_empty() {
            return Ok(());
        }
        let n = env_ids.len();
        let (t, d) = (self.head().frames(), self.head().features());
        for (j, (&env, frame)) in env_ids.iter().zip(frames.chunks_exact(frame_len)).enumerate() {
            let pair = &mut self.pairs[j * 2 * frame_len..(j + 1) * 2 * frame_len];
            let (cur, prev) = pair.split_at_mut(frame_len);
            cur.copy_from_slice(frame);
            prev.copy_from_slice(self.prev[env].latest().unwrap_or(frame));
            self.prev[env].push(frame)?;
        }
        on_lanes(
            &mut self.lanes,
            n,
            (&self.pairs, 2 * frame_len),
            (&mut self.feats, d),
            |lane, pairs, batch, feats| lane.encoder.run_into(pairs, batch, feats),
        )?;
        for (j, &env) in env_ids.iter().enumerate() {
            let ring = &mut self.rings[env];
            ring.push(&self.feats[j * d..(j + 1) * d])?;
            ring.stack_into(&mut self.window[j * t * d..(j + 1) * t * d])?;
        }
        on_lanes(
            &mut self.lanes,
            n,
            (&self.window, t * d),
            (&mut self.output, t * 3),
            |lane, window, batch, out| lane.head.run_into(window, batch, out),
        )?;
        keep_last_steps(&mut self.estimates, env_ids, &self.output, t);
        Ok(())
    }

    fn estimate(&self, env: usize) -> Option<[f64; 3]> {
        self.estimates.get(env).copied().flatten().map(to_f64)
    }

    fn reset_env(&mut self, env: usize) -> Result<()> {
        check_env(env, self.rings.len())?;
        self.prev[env].reset();
        self.rings[env].reset();
        self.estimates[env] = None;
        Ok(())
    }
}

impl_loaded_model!(FrameEncoder, TemporalHead);
