//! Cost of one camera frame: full-stack vs streaming estimator, single env (and 16 envs for
//! the batched case). `FFPM_BENCH_MODEL=path/to/model.onnx` benches another model (its
//! streaming parts by the `X.encoder.onnx` / `X.head.onnx` convention); the default is the
//! tiny test fixture. ONNX Runtime comes from `TACTILE_GYM_ORT_LIB` or the onnxruntime wheel.

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use ffpm::{BatchEstimator, ForceEstimator, ModelOptions, StreamingEstimator, StreamingPaths};

fn model_path() -> PathBuf {
    std::env::var_os("FFPM_BENCH_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|| common::fixture("ffpm_t4.onnx"))
}

/// A few different frames to cycle through, so each tick sees new pixels.
fn frames(frame_len: usize, envs: usize) -> Vec<Vec<u8>> {
    let mut rng = common::Rng::new(9);
    (0..8)
        .map(|_| {
            (0..envs)
                .flat_map(|_| rng.frame().into_iter().cycle().take(frame_len).collect::<Vec<_>>())
                .collect()
        })
        .collect()
}

fn bench_tick(c: &mut Criterion, name: &str, est: &mut dyn ForceEstimator) {
    let envs = est.num_envs();
    let ids: Vec<usize> = (0..envs).collect();
    let inputs = frames(est.frame_len(), envs);
    let mut i = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            i = (i + 1) % inputs.len();
            est.on_frames(&ids, &inputs[i]).expect("tick");
            black_box(est.estimate(0))
        })
    });
}

fn ffpm(c: &mut Criterion) {
    if !common::runtime() {
        return;
    }
    let path = model_path();
    let opts = ModelOptions::default();
    println!("model: {} (intra_threads = {})", path.display(), opts.intra_threads);
    for envs in [1, 16] {
        match BatchEstimator::load(&path, envs, &opts) {
            Ok(mut full) => bench_tick(c, &format!("full_stack/{envs}_env"), &mut full),
            Err(e) => eprintln!("SKIP full_stack: {e}"),
        }
        let parts = StreamingPaths::for_model(&path);
        match StreamingEstimator::load_parts(&parts.encoder, &parts.head, envs, &opts) {
            Ok(mut streaming) => bench_tick(c, &format!("streaming/{envs}_env"), &mut streaming),
            Err(e) => eprintln!("SKIP streaming: {e}"),
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(40).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = ffpm
}
criterion_main!(benches);
