//! Shared test helpers: find ONNX Runtime, locate fixtures, make deterministic frames.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub const T: usize = 4;
pub const H: usize = 64;
pub const W: usize = 64;
pub const FRAME_LEN: usize = 3 * H * W;

/// `tests/fixtures/ffpm/` at the workspace root.
pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/ffpm")
}

pub fn fixture(name: &str) -> PathBuf {
    fixtures().join(name)
}

/// The ONNX Runtime library: `TACTILE_GYM_ORT_LIB`, else the one inside the `onnxruntime`
/// package of the workspace's `.venv` Python, else of `python3`.
pub fn find_runtime() -> Option<PathBuf> {
    if let Some(p) = ffpm::find_runtime_from_env() {
        return Some(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    let script = "import glob, os, onnxruntime\n\
                  d = os.path.join(os.path.dirname(onnxruntime.__file__), 'capi')\n\
                  libs = sorted(glob.glob(os.path.join(d, 'libonnxruntime.so*')))\n\
                  print(libs[-1] if libs else '')";
    for python in [venv.as_os_str(), "python3".as_ref()] {
        let Ok(out) = Command::new(python).args(["-c", script]).output() else {
            continue;
        };
        let path = String::from_utf8_lossy(&out.stdout).trim().to_string();
        if out.status.success() && !path.is_empty() {
            return Some(PathBuf::from(path));
        }
    }
    None
}

/// Loads ONNX Runtime; `false` (after printing why) when no library exists on this machine,
/// in which case the calling test returns early.
pub fn runtime() -> bool {
    match find_runtime() {
        Some(path) => match ffpm::init_runtime(&path) {
            Ok(()) => true,
            Err(e) => panic!("found ONNX Runtime at {} but could not load it: {e}", path.display()),
        },
        None => {
            eprintln!(
                "SKIP: no ONNX Runtime library found (set TACTILE_GYM_ORT_LIB or install onnxruntime \
                 for .venv/bin/python or python3)"
            );
            false
        }
    }
}

/// Deterministic pseudo-random bytes (xorshift64*).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// A CHW frame: a random brightness level plus noise, so the tiny models' outputs vary.
    pub fn frame(&mut self) -> Vec<u8> {
        let base = (self.next_u64() % 256) as i32;
        (0..FRAME_LEN)
            .map(|_| (base + (self.next_u64() % 81) as i32 - 40).clamp(0, 255) as u8)
            .collect()
    }
}

pub fn max_abs_diff(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max)
}
