//! Loading the full model: good files load, each kind of bad file is refused with a message
//! that says what was expected and what the file holds, and runs check their input.

mod common;

use common::{fixture, Rng, FRAME_LEN, H, T, W};
use ffpm::{FfpmError, FfpmModel, FrameEncoder, ModelOptions, TemporalHead};
use ndarray::Array5;

fn load_err(name: &str) -> String {
    match FfpmModel::load(fixture(name), &ModelOptions::default()) {
        Ok(_) => panic!("{name} should be refused"),
        Err(e) => {
            assert!(
                matches!(&e, FfpmError::Model { path, .. } if path.ends_with(name)),
                "{name}: {e}"
            );
            println!("{name}: {e}");
            e.to_string()
        }
    }
}

#[test]
fn good_model_loads_and_reports_its_shape() {
    if !common::runtime() {
        return;
    }
    let model = FfpmModel::load(fixture("ffpm_t4.onnx"), &ModelOptions::default()).expect("load");
    assert_eq!(
        (model.frames(), model.height(), model.width(), model.frame_len()),
        (T, H, W, FRAME_LEN)
    );
    let enc = FrameEncoder::load(fixture("ffpm_t4.encoder.onnx"), &ModelOptions::default())
        .expect("encoder");
    assert_eq!((enc.height(), enc.width(), enc.features()), (H, W, 16));
    let head = TemporalHead::load(
        fixture("ffpm_t4.head.onnx"),
        &ModelOptions { intra_threads: 2, ..ModelOptions::default() },
    )
    .expect("head");
    assert_eq!((head.frames(), head.features()), (T, 16));
}

#[test]
fn bad_models_are_refused_with_what_was_expected() {
    if !common::runtime() {
        return;
    }
    let cases = [
        ("bad_rank.onnx", "expected input `frames` [batch, T, 3, H, W] uint8, file has `frames` [batch, 3, 64, 64] uint8"),
        ("bad_channels.onnx", "file has `frames` [batch, 4, 1, 64, 64] uint8"),
        ("bad_float_input.onnx", "file has `frames` [batch, 4, 3, 64, 64] float32"),
        ("bad_output.onnx", "expected output `force_n` [batch, T=4, 3] float32, file has `force_n` [batch, 4, 2] float32"),
        ("bad_input_name.onnx", "file has `input` [batch, 4, 3, 64, 64] uint8"),
        ("bad_fixed_batch.onnx", "file has `frames` [1, 4, 3, 64, 64] uint8"),
        ("empty.onnx", "the file is empty"),
        ("corrupt.onnx", "ONNX Runtime could not load it"),
        ("does_not_exist.onnx", "cannot open the file"),
    ];
    for (name, want) in cases {
        let msg = load_err(name);
        assert!(msg.contains(want), "{name}: `{msg}` lacks `{want}`");
    }
    // A streaming part handed to the full loader, and the reverse.
    assert!(load_err("ffpm_t4.encoder.onnx")
        .contains("file has `frame_pair` [batch, 2, 3, 64, 64] uint8"));
    let err = FrameEncoder::load(fixture("ffpm_t4.onnx"), &ModelOptions::default())
        .expect_err("should be refused")
        .to_string();
    assert!(
        err.contains("expected input `frame_pair` [batch, 2, 3, H, W] uint8, file has `frames`"),
        "{err}"
    );
    let err = TemporalHead::load(fixture("ffpm_t4.encoder.onnx"), &ModelOptions::default())
        .expect_err("should be refused")
        .to_string();
    assert!(err.contains("expected input `features` [batch, T, D] float32"), "{err}");
}

#[test]
fn run_checks_shapes_and_returns_forces() {
    if !common::runtime() {
        return;
    }
    let mut model =
        FfpmModel::load(fixture("ffpm_t4.onnx"), &ModelOptions::default()).expect("load");
    let mut rng = Rng::new(1);
    let data: Vec<u8> = (0..2 * T).flat_map(|_| rng.frame()).collect();
    let frames = Array5::from_shape_vec((2, T, 3, H, W), data.clone()).expect("shape");
    let forces = model.run(frames.view()).expect("run");
    assert_eq!(forces.shape(), &[2, T, 3]);
    assert!(forces.iter().all(|f| f.is_finite()));
    assert!(
        (forces[[0, T - 1, 0]] - forces[[1, T - 1, 0]]).abs() > 1e-3,
        "different inputs give different forces"
    );

    let mut out = vec![0.0f32; 2 * T * 3];
    model.run_into(&data, 2, &mut out).expect("run_into");
    assert_eq!(out.as_slice(), forces.as_slice().expect("contiguous"));

    let wrong = Array5::<u8>::zeros((1, T, 3, H, W / 2));
    let err = model.run(wrong.view()).expect_err("should be refused");
    assert!(matches!(err, FfpmError::Shape { .. }), "{err}");
    assert!(err.to_string().contains("[1, 4, 3, 64, 32]"), "{err}");
    assert!(matches!(model.run_into(&data[1..], 2, &mut out), Err(FfpmError::Shape { .. })));
    assert!(matches!(model.run_into(&[], 0, &mut []), Err(FfpmError::Shape { .. })));

    // A non-contiguous view is copied, not refused.
    let big = Array5::from_shape_vec((2, T, 3, H, W), data).expect("shape");
    let strided = big.slice(ndarray::s![..;-1, .., .., .., ..]);
    let rev = model.run(strided).expect("strided run");
    assert!((rev[[0, T - 1, 1]] - forces[[1, T - 1, 1]]).abs() < 1e-6);
}
