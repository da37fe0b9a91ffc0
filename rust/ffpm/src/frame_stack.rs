//! Per-env ring buffer of the latest T camera frames (or per-frame features), read out oldest
//! first, with the start-up padding that keeps Eq. 1 of the paper meaningful.
//!
//! # Start-up (fewer than T frames since reset)
//!
//! The stack is padded at the front with copies of the **oldest available frame**: after the
//! frames i₁, i₂ of an episode, a T = 4 stack reads `[i₁, i₁, i₁, i₂]`. The model computes
//! Eq. 1 on what it is given, so the padded slots have zero difference images
//! (|i₁ − i₁| = 0) and only real motion shows up: Δ = `[0, 0, 0, |i₂ − i₁|]` (slot 0 takes
//! Eq. 1's first case, |s₁ − s₀|, which is also 0 here). After one frame every slot is i₁ and
//! every difference is zero, as for a sensor at rest. Zero padding would instead fake a jump
//! from a black image, and repeating the newest frame would hide the one real difference.
//!
//! The streaming form pads its feature ring the same way (see [`crate::streaming`]), so both
//! forms agree from the first frame on.

use crate::error::{FfpmError, Result};

/// The latest `frames` items of `item_len` elements each: CHW `u8` camera frames by default,
/// or `f32` per-frame features in the streaming estimator.
#[derive(Debug, Clone)]
pub struct FrameStack<E = u8> {
    frames: usize,
    item_len: usize,
    buf: Vec<E>,
    /// Slot the next push writes.
    next: usize,
    len: usize,
}

impl<E: Copy + Default> FrameStack<E> {
    /// A stack of `frames` (T) items of `item_len` elements (3 · H · W for camera frames).
    pub fn new(frames: usize, item_len: usize) -> Result<Self> {
        if frames == 0 {
            return Err(FfpmError::config("frames", "the stack needs at least 1 frame"));
        }
        if item_len == 0 {
            return Err(FfpmError::config("item_len", "a frame needs at least 1 element"));
        }
        Ok(Self { frames, item_len, buf: vec![E::default(); frames * item_len], next: 0, len: 0 })
    }

    /// T, the number of items a full stack holds.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Elements per item.
    pub fn item_len(&self) -> usize {
        self.item_len
    }

    /// Items pushed since the last reset, at most T.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets every item; the buffer is kept.
    pub fn reset(&mut self) {
        self.next = 0;
        self.len = 0;
    }

    /// Appends the newest item, dropping the oldest once T are held.
    pub fn push(&mut self, item: &[E]) -> Result<()> {
        if item.len() != self.item_len {
            return Err(FfpmError::shape(
                format!("a frame of {} elements", self.item_len),
                format!("{} elements", item.len()),
            ));
        }
        self.slot_mut(self.next).copy_from_slice(item);
        self.next = (self.next + 1) % self.frames;
        self.len = (self.len + 1).min(self.frames);
        Ok(())
    }

    /// The newest item, if any.
    pub fn latest(&self) -> Option<&[E]> {
        (self.len > 0).then(|| self.slot((self.next + self.frames - 1) % self.frames))
    }

    /// Writes the T items oldest first into `out` (length T · item_len), padding the front with
    /// the oldest item while fewer than T have been pushed (see the module docs). An empty stack
    /// is an error: there is nothing to pad with.
    pub fn stack_into(&self, out: &mut [E]) -> Result<()> {
        if out.len() != self.frames * self.item_len {
            return Err(FfpmError::shape(
                format!("a buffer of {} elements", self.frames * self.item_len),
                format!("{} elements", out.len()),
            ));
        }
        if self.len == 0 {
            return Err(FfpmError::shape("a stack with at least 1 frame", "0 frames since reset"));
        }
        let oldest = (self.next + self.frames - self.len) % self.frames;
        let pad = self.frames - self.len;
        for (i, dst) in out.chunks_exact_mut(self.item_len).enumerate() {
            let k = i.saturating_sub(pad);
            dst.copy_from_slice(self.slot((oldest + k) % self.frames));
        }
        Ok(())
    }

    fn slot(&self, i: usize) -> &[E] {
        &self.buf[i * self.item_len..(i + 1) * self.item_len]
    }

    fn slot_mut(&mut self, i: usize) -> &mut [E] {
        &mut self.buf[i * self.item_len..(i + 1) * self.item_len]
    }
}
