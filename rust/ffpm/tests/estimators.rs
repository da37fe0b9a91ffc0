//! Batched and streaming estimators: the two model forms agree, batching does not change
//! results, and bad tick input is refused without changing state.

mod common;

use std::path::{Path, PathBuf};

use common::{fixture, max_abs_diff, Rng, FRAME_LEN, T};
use ffpm::{
    BatchEstimator, FfpmError, FfpmModel, ForceEstimator, FrameStack, LoadedModel, ModelOptions,
    StreamingEstimator, StreamingPaths, TemporalHead,
};
use ndarray::ArrayView5;

const TOL_N: f64 = 1e-5;

fn full(n: usize) -> BatchEstimator {
    BatchEstimator::load(fixture("ffpm_t4.onnx"), n, &ModelOptions::default()).expect("full model")
}

fn streaming(n: usize) -> StreamingEstimator {
    StreamingEstimator::load(fixture("ffpm_t4.onnx"), n, &ModelOptions::default())
        .expect("streaming parts")
}

#[test]
fn naming_convention() {
    let p = StreamingPaths::for_model("models/ffpm_t4.onnx");
    assert_eq!(p.encoder, PathBuf::from("models/ffpm_t4.encoder.onnx"));
    assert_eq!(p.head, PathBuf::from("models/ffpm_t4.head.onnx"));
    let q = StreamingPaths::for_model(Path::new("/m/v1.2/model"));
    assert_eq!(
        (q.encoder, q.head),
        (PathBuf::from("/m/v1.2/model.encoder.onnx"), PathBuf::from("/m/v1.2/model.head.onnx"))
    );
}

#[test]
fn full_and_streaming_forms_agree() {
    if !common::runtime() {
        return;
    }
    let n = 3;
    let (mut a, mut b) = (full(n), streaming(n));
    let mut reference =
        FfpmModel::load(fixture("ffpm_t4.onnx"), &ModelOptions::default()).expect("reference");
    let mut ref_stacks: Vec<FrameStack> =
        (0..n).map(|_| FrameStack::new(T, FRAME_LEN).expect("stack")).collect();
    let mut rng = Rng::new(7);
    let (mut worst, mut compared) = (0.0f64, 0);
    for tick in 0..14 {
        if tick == 8 {
            // An episode reset in the middle: start-up padding again for env 1.
            a.reset_env(1).expect("reset");
            b.reset_env(1).expect("reset");
            ref_stacks[1].reset();
            assert!(a.estimate(1).is_none() && b.estimate(1).is_none());
        }
        // Envs tick on different schedules, so the batches differ in size and membership.
        let ids: Vec<usize> = (0..n).filter(|&e| (tick + e) % (e + 1) == 0).collect();
        let frames: Vec<u8> = ids.iter().flat_map(|_| rng.frame()).collect();
        a.on_frames(&ids, &frames).expect("full tick");
        b.on_frames(&ids, &frames).expect("streaming tick");
        for (&env, frame) in ids.iter().zip(frames.chunks_exact(FRAME_LEN)) {
            ref_stacks[env].push(frame).expect("push");
            let mut stack = vec![0u8; T * FRAME_LEN];
            ref_stacks[env].stack_into(&mut stack).expect("stack");
            let view = ArrayView5::from_shape((1, T, 3, 64, 64), &stack).expect("view");
            let out = reference.run(view).expect("reference run");
            let want = [0, 1, 2].map(|i| f64::from(out[[0, T - 1, i]]));
            let (fa, fb) = (
                a.estimate(env).expect("full estimate"),
                b.estimate(env).expect("streaming estimate"),
            );
            assert!(
                max_abs_diff(fa, want) < 1e-6,
                "full estimator vs reference at tick {tick} env {env}"
            );
            let diff = max_abs_diff(fa, fb);
            assert!(diff <= TOL_N, "tick {tick} env {env}: full {fa:?} vs streaming {fb:?}");
            worst = worst.max(diff);
            compared += 1;
        }
    }
    println!(
        "full vs streaming: {compared} estimates, max |diff| = {worst:.2e} N (tolerance {TOL_N:e})"
    );
}

#[test]
fn batched_and_one_by_one_agree() {
    if !common::runtime() {
        return;
    }
    let n = 4;
    let (mut batched, mut single) = (full(n), full(n));
    let (mut s_batched, mut s_single) = (streaming(n), streaming(n));
    let mut rng = Rng::new(11);
    let mut worst = 0.0f64;
    for _ in 0..6 {
        let ids: Vec<usize> = (0..n).collect();
        let frames: Vec<u8> = ids.iter().flat_map(|_| rng.frame()).collect();
        batched.on_frames(&ids, &frames).expect("batched");
        s_batched.on_frames(&ids, &frames).expect("batched streaming");
        for (&env, frame) in ids.iter().zip(frames.chunks_exact(FRAME_LEN)) {
            single.on_frames(&[env], frame).expect("single");
            s_single.on_frames(&[env], frame).expect("single streaming");
        }
        for env in 0..n {
            let pairs = [
                (batched.estimate(env), single.estimate(env)),
                (s_batched.estimate(env), s_single.estimate(env)),
            ];
            for (x, y) in pairs {
                let d = max_abs_diff(x.expect("estimate"), y.expect("estimate"));
                assert!(d <= TOL_N, "env {env}: batched vs one-by-one differ by {d}");
                worst = worst.max(d);
            }
        }
    }
    println!("batched vs one-by-one: max |diff| = {worst:.2e} N");
}

#[test]
fn head_ignores_the_pair_partner_of_slot_0() {
    if !common::runtime() {
        return;
    }
    // Contract point 2, checked on the fixture: slot 0's difference-branch features (8..16)
    // do not reach the output.
    let mut head =
        TemporalHead::load(fixture("ffpm_t4.head.onnx"), &ModelOptions::default()).expect("head");
    let d = head.features();
    let mut rng = Rng::new(3);
    let mut feats: Vec<f32> = (0..T * d).map(|_| (rng.next_u64() % 1000) as f32 / 1000.0).collect();
    let (mut y0, mut y1) = (vec![0.0; T * 3], vec![0.0; T * 3]);
    head.run_into(&feats, 1, &mut y0).expect("run");
    for v in &mut feats[d / 2..d] {
        *v += 0.5;
    }
    head.run_into(&feats, 1, &mut y1).expect("run");
    assert_eq!(y0, y1);
    feats[0] += 0.5; // slot 0's CNN features do matter
    head.run_into(&feats, 1, &mut y1).expect("run");
    assert_ne!(y0, y1);
}

#[test]
fn bad_ticks_are_refused_without_changing_state() {
    if !common::runtime() {
        return;
    }
    let mut rng = Rng::new(5);
    let mut estimators: Vec<Box<dyn ForceEstimator>> =
        vec![Box::new(full(2)), Box::new(streaming(2))];
    for est in &mut estimators {
        let f0 = rng.frame();
        est.on_frames(&[0], &f0).expect("tick");
        let before = est.estimate(0);
        let two: Vec<u8> = [rng.frame(), rng.frame()].concat();
        for (ids, frames) in
            [(&[0, 0][..], &two[..]), (&[0, 2][..], &two[..]), (&[0, 1][..], &two[1..])]
        {
            let err = est.on_frames(ids, frames).expect_err("should be refused");
            assert!(matches!(err, FfpmError::Shape { .. }), "{err}");
        }
        assert_eq!(est.estimate(0), before);
        assert!(est.estimate(1).is_none() && est.estimate(7).is_none());
        assert!(est.on_frames(&[], &[]).is_ok());
        assert!(matches!(est.reset_env(9), Err(FfpmError::Shape { .. })));
        assert_eq!(est.num_envs(), 2);
        assert_eq!(est.frame_len(), FRAME_LEN);
    }
}

#[test]
fn mismatched_streaming_parts_are_refused() {
    if !common::runtime() {
        return;
    }
    let opts = ModelOptions::default();
    let err = StreamingEstimator::load_parts(
        &fixture("ffpm_t4.encoder.onnx"),
        &fixture("bad_head_width.onnx"),
        1,
        &opts,
    )
    .expect_err("should be refused");
    assert!(err.to_string().contains("has D = 17 but the encoder"), "{err}");
    let err = StreamingEstimator::load(fixture("bad_rank.onnx"), 1, &opts)
        .expect_err("should be refused");
    assert!(err.to_string().contains("bad_rank.encoder.onnx"), "{err}");
    println!("{err}");
}

#[test]
fn single_env_sessions_are_compiled_for_batch_one_and_agree_with_batched_ones() {
    if !common::runtime() {
        return;
    }
    // One env: both estimators compile their sessions for batch 1 (ModelOptions::for_envs).
    let (mut one_full, mut one_stream) = (full(1), streaming(1));
    assert!(one_full.model().batch_of_one());
    assert!(one_stream.encoder().batch_of_one() && one_stream.head().batch_of_one());
    let (mut wide_full, mut wide_stream) = (full(2), streaming(2));
    assert!(!wide_full.model().batch_of_one() && !wide_stream.encoder().batch_of_one());
    let mut rng = Rng::new(5);
    let mut worst = 0.0f64;
    for _ in 0..6 {
        let frame = rng.frame();
        one_full.on_frames(&[0], &frame).expect("one env, full");
        one_stream.on_frames(&[0], &frame).expect("one env, streaming");
        wide_full.on_frames(&[0], &frame).expect("two envs, full");
        wide_stream.on_frames(&[0], &frame).expect("two envs, streaming");
        for (a, b) in [
            (one_full.estimate(0), wide_full.estimate(0)),
            (one_stream.estimate(0), wide_stream.estimate(0)),
        ] {
            let d = max_abs_diff(a.expect("estimate"), b.expect("estimate"));
            assert!(d <= TOL_N, "batch-1 vs dynamic session differ by {d}");
            worst = worst.max(d);
        }
    }
    println!("batch-1 vs dynamic sessions: max |diff| = {worst:.2e} N");

    // A batch-1 session refuses larger batches with a shape error, and cannot serve 2 envs.
    let opts = ModelOptions { batch_of_one: true, ..ModelOptions::default() };
    let mut model = FfpmModel::load(fixture("ffpm_t4.onnx"), &opts).expect("batch-1 model");
    let frames = vec![0u8; 2 * T * FRAME_LEN];
    let mut out = vec![0.0f32; 2 * T * 3];
    let err = model.run_into(&frames, 2, &mut out).expect_err("batch 2 on a batch-1 session");
    assert!(
        matches!(&err, FfpmError::Shape { expected, got } if expected.contains("batch_of_one") && got == "batch 2"),
        "{err}"
    );
    let err = BatchEstimator::new(model, 2).expect_err("2 envs on a batch-1 session");
    assert!(matches!(&err, FfpmError::Config { field, .. } if field == "n_envs"), "{err}");
    let err = StreamingEstimator::load(fixture("ffpm_t4.onnx"), 2, &opts)
        .expect_err("2 envs, batch_of_one");
    assert!(err.to_string().contains("batch_of_one"), "{err}");
}

#[test]
fn lanes_split_the_batch_and_give_the_same_bits() {
    if !common::runtime() {
        return;
    }
    let n = 7;
    let opts = |lanes| ModelOptions { lanes, ..ModelOptions::default() };
    let mut one = StreamingEstimator::load(fixture("ffpm_t4.onnx"), n, &opts(1)).expect("1 lane");
    let mut three =
        StreamingEstimator::load(fixture("ffpm_t4.onnx"), n, &opts(3)).expect("3 lanes");
    assert_eq!((one.lanes(), three.lanes()), (1, 3));
    let few = StreamingEstimator::load(fixture("ffpm_t4.onnx"), 2, &opts(8)).expect("2 envs");
    assert_eq!(few.lanes(), 2, "no more lanes than envs");
    let mut rng = Rng::new(5);
    // every env, then uneven subsets (fewer envs than lanes too), then nothing
    let ticks: [&[usize]; 6] =
        [&[0, 1, 2, 3, 4, 5, 6], &[1, 3, 4, 6], &[2], &[0, 5], &[], &[6, 0, 3, 1, 2]];
    for ids in ticks {
        let frames: Vec<u8> = ids.iter().flat_map(|_| rng.frame()).collect();
        one.on_frames(ids, &frames).expect("1 lane tick");
        three.on_frames(ids, &frames).expect("3 lanes tick");
        for env in 0..n {
            assert_eq!(one.estimate(env), three.estimate(env), "env {env} after {ids:?}");
        }
    }
    assert!((0..n).all(|env| three.estimate(env).is_some()));
}
