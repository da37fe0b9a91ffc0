//! The observer: raw FFPM held between frames, EWRC corrections only from delivered readings.

mod common;

use common::{fixture, Rng, FRAME_LEN};
use ffpm::{
    BatchEstimator, Correction, EwrcConfig, ForceEstimator, ForceObserver, ModelOptions,
    StreamingEstimator,
};

fn observer(correction: Correction, n: usize) -> ForceObserver {
    let est = StreamingEstimator::load(fixture("ffpm_t4.onnx"), n, &ModelOptions::default())
        .expect("model");
    // α = 0.8: the residual weights sum to 0.9994, so a constant offset is removed in full.
    ForceObserver::new(
        Box::new(est),
        correction,
        EwrcConfig { alpha: 0.8, ..EwrcConfig::default() },
    )
    .expect("observer")
}

#[test]
fn raw_matches_the_estimator_and_ewrc_without_readings_adds_nothing() {
    if !common::runtime() {
        return;
    }
    let mut raw = observer(Correction::Raw, 2);
    let mut ewrc = observer(Correction::Ewrc, 2);
    let mut reference =
        BatchEstimator::load(fixture("ffpm_t4.onnx"), 2, &ModelOptions::default()).expect("model");
    let mut rng = Rng::new(3);
    assert!(raw.estimate(0).is_none(), "no estimate before the first frame");
    for step in 0..24 {
        // Env 0 ticks every 4th step, env 1 every 2nd.
        let ids: Vec<usize> =
            [0usize, 1].into_iter().filter(|&e| step % (4 - 2 * e) == 0).collect();
        let frames: Vec<u8> = ids.iter().flat_map(|_| rng.frame()).collect();
        raw.on_step(&ids, &frames, &vec![None; ids.len()]).expect("step");
        ewrc.on_step(&ids, &frames, &vec![None; ids.len()]).expect("step");
        reference.on_frames(&ids, &frames).expect("reference");
        for e in 0..2 {
            let (a, b, c) = (raw.estimate(e), ewrc.estimate(e), reference.estimate(e));
            let (a, b, c) = (a.expect("raw"), b.expect("ewrc"), c.expect("reference"));
            for k in 0..3 {
                assert!((a[k] - c[k]).abs() < 1e-5, "raw {a:?} vs full model {c:?}");
                assert!((b[k] - a[k]).abs() < 1e-12, "EWRC changed the estimate with no readings");
            }
        }
    }
    assert!(raw.on_step(&[0], &vec![0; FRAME_LEN], &[]).is_err(), "a missing F/T slot is an error");
}

#[test]
fn ewrc_removes_a_constant_offset_between_readings_and_model() {
    if !common::runtime() {
        return;
    }
    let mut obs = observer(Correction::Ewrc, 1);
    let mut rng = Rng::new(5);
    let frame = rng.frame();
    // A static scene: the model's output is constant, the sensor reads 0.5 N more.
    let mut fp = None;
    for _ in 0..20 {
        let reading = fp.map(|f: [f64; 3]| [f[0] + 0.5, f[1] + 0.5, f[2] + 0.5]);
        obs.on_step(&[0], &frame, &[reading]).expect("step");
        fp = fp.or_else(|| obs.estimate(0));
    }
    let (fp, fc) = (fp.expect("fp"), obs.estimate(0).expect("fc"));
    println!("FFPM {fp:?} -> corrected {fc:?}");
    for k in 0..3 {
        assert!((fc[k] - fp[k] - 0.5).abs() < 0.01, "offset not removed: {fp:?} -> {fc:?}");
    }
}
