//! The full-stack FFPM model: `frames` [batch, T, 3, H, W] uint8 in, `force_n` [batch, T, 3]
//! float32 newtons out, checked against that contract when the file is loaded.

use std::path::Path;

use ndarray::{Array3, ArrayView5};
use ort::value::TensorElementType;

use crate::contract::{impl_loaded_model, CheckedSession, Dim, ModelOptions, TensorSpec};
use crate::error::{FfpmError, Result};

/// Input name of the full model.
pub const FRAMES_INPUT: &str = "frames";
/// Output name of the full model and of the streaming head: per-frame forces in newtons.
pub const FORCE_OUTPUT: &str = "force_n";

const INPUT_SPEC: TensorSpec = TensorSpec {
    name: FRAMES_INPUT,
    dims: &[Dim::Batch, Dim::Sym("T"), Dim::Fixed(3), Dim::Sym("H"), Dim::Sym("W")],
    ty: TensorElementType::Uint8,
};
const OUTPUT_SPEC: TensorSpec = TensorSpec {
    name: FORCE_OUTPUT,
    dims: &[Dim::Batch, Dim::Sym("T"), Dim::Fixed(3)],
    ty: TensorElementType::Float32,
};

/// A loaded full-stack FFPM: one ONNX Runtime session.
#[derive(Debug)]
pub struct FfpmModel {
    session: CheckedSession,
    frames: usize,
    height: usize,
    width: usize,
}

impl FfpmModel {
    /// Opens `path` and checks its inputs and outputs against the contract: exactly one input
    /// `frames` [batch, T, 3, H, W] uint8 with a dynamic batch and fixed T, H, W, and exactly
    /// one output `force_n` [batch, T, 3] float32.
    pub fn load(path: impl AsRef<Path>, opts: &ModelOptions) -> Result<Self> {
        let contract = (&[INPUT_SPEC][..], &[OUTPUT_SPEC][..]);
        let (session, [frames, height, width]) =
            CheckedSession::open(path.as_ref(), opts, contract, ["T", "H", "W"])?;
        Ok(Self { session, frames, height, width })
    }

    /// T, the number of frames in one stack.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// H, the frame height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// W, the frame width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Bytes in one CHW frame: 3 · H · W.
    pub fn frame_len(&self) -> usize {
        3 * self.height * self.width
    }

    /// Forces [batch, T, 3] in newtons for a batch of frame stacks [batch, T, 3, H, W].
    pub fn run(&mut self, frames: ArrayView5<u8>) -> Result<Array3<f32>> {
        let (b, t, c, h, w) = frames.dim();
        if (t, c, h, w) != (self.frames, 3, self.height, self.width) || b == 0 {
            return Err(FfpmError::shape(
                format!("frames [batch >= 1, {}, 3, {}, {}]", self.frames, self.height, self.width),
                format!("{:?}", frames.shape()),
            ));
        }
        let frames = frames.as_standard_layout();
        let data = frames
            .as_slice()
            .ok_or_else(|| FfpmError::shape("a contiguous array", "a strided view"))?;
        let mut out = Array3::<f32>::zeros((b, t, 3));
        let out_slice = out
            .as_slice_mut()
            .ok_or_else(|| FfpmError::shape("a contiguous output", "a strided one"))?;
        self.run_into(data, b, out_slice)?;
        Ok(out)
    }

    /// As [`run`](Self::run) on flat buffers: `frames` holds `batch` stacks of T CHW frames,
    /// oldest first; `out` receives `batch · T · 3` forces in newtons.
    pub fn run_into(&mut self, frames: &[u8], batch: usize, out: &mut [f32]) -> Result<()> {
        let shape = [batch, self.frames, 3, self.height, self.width];
        let out_shape = [batch, self.frames, 3];
        self.session.run(FORCE_OUTPUT, "frame bytes", (&shape, frames), (&out_shape, out))
    }
}

impl_loaded_model!(FfpmModel);
