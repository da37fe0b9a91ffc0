//! EWRC (Sec. III-E): neutral on zero residuals, removes a constant bias, never uses readings
//! that have not arrived, and the printed vs consistent prediction forms on a lagging FFPM.

mod common;

use common::{max_abs_diff, Rng};
use ffpm::{correct_frames, observe_rows, Ewrc, EwrcConfig, FfpmError};

const CAMERA_HZ: f64 = 50.0;
const TICKS: usize = 4; // 200 Hz control / 50 Hz camera

fn printed() -> EwrcConfig {
    EwrcConfig { printed_form: true, ..EwrcConfig::default() }
}

/// Runs `ewrc` over frame-rate series, feeding frame t the reading of frame t − d.
fn run(cfg: EwrcConfig, fp: &[[f64; 3]], fr: &[Option<[f64; 3]>]) -> Vec<[[f64; 3]; TICKS]> {
    let mut e = Ewrc::new(cfg).expect("config");
    let d = cfg.delay_frames;
    (0..fp.len())
        .map(|t| {
            e.update_frame(fp[t], t.checked_sub(d).and_then(|i| fr[i])).expect("update");
            [0, 1, 2, 3].map(|p| e.predict(p))
        })
        .collect()
}

fn truth(tau_frames: f64) -> [f64; 3] {
    let w = 2.0 * std::f64::consts::PI * 1.0 / CAMERA_HZ; // 1 Hz, per frame
    [
        (w * tau_frames).sin(),
        0.5 * (w * tau_frames + 1.0).sin(),
        2.0 + 0.8 * (w * tau_frames + 2.0).sin(),
    ]
}

#[test]
fn zero_residuals_leave_the_estimate_unchanged() {
    let fp: Vec<[f64; 3]> = (0..40).map(|t| truth(t as f64)).collect();
    let fr: Vec<Option<[f64; 3]>> = fp.iter().copied().map(Some).collect();
    for cfg in [EwrcConfig::default(), printed()] {
        for (t, preds) in run(cfg, &fp, &fr).iter().enumerate() {
            for pred in preds {
                assert_eq!(*pred, fp[t], "printed_form = {}", cfg.printed_form);
            }
        }
    }
}

#[test]
fn constant_bias_is_removed() {
    let bias = 0.5;
    let n = 60;
    let fr: Vec<[f64; 3]> = (0..n).map(|t| truth(t as f64)).collect();
    let fp: Vec<[f64; 3]> = fr.iter().map(|f| f.map(|v| v + bias)).collect();
    let fr_opt: Vec<_> = fr.iter().copied().map(Some).collect();
    for alpha in [0.8, 0.5] {
        let cfg = EwrcConfig { alpha, beta: 1.0 - alpha, ..EwrcConfig::default() };
        let out = run(cfg, &fp, &fr_opt);
        let warm = cfg.delay_frames + cfg.horizon;
        let left = (warm..n).map(|t| max_abs_diff(out[t][0], fr[t])).fold(0.0, f64::max);
        let removed = 1.0 - left / bias;
        println!(
            "alpha = {alpha}: {:.2} % of a {bias} N bias removed from frame {warm} on",
            100.0 * removed
        );
        if alpha == 0.8 {
            assert!(removed >= 0.9, "default alpha removes only {removed}");
        }
        // Before any reading has arrived nothing is corrected.
        for t in 0..cfg.delay_frames {
            assert_eq!(out[t][0], fp[t]);
        }
    }
}

#[test]
fn output_never_uses_readings_that_have_not_arrived() {
    let n = 40;
    let spike_at = 20;
    let fp: Vec<[f64; 3]> = (0..n).map(|t| truth(t as f64 - 2.0)).collect();
    let fr: Vec<Option<[f64; 3]>> = (0..n).map(|t| Some(truth(t as f64))).collect();
    let mut spiked = fr.clone();
    spiked[spike_at] = Some([50.0, -50.0, 50.0]);
    for cfg in [EwrcConfig::default(), printed()] {
        let (a, b) = (run(cfg, &fp, &fr), run(cfg, &fp, &spiked));
        let arrives = spike_at + cfg.delay_frames;
        for t in 0..arrives {
            assert_eq!(
                a[t], b[t],
                "frame {t}: the reading of frame {spike_at} arrives only at frame {arrives}"
            );
        }
        assert_ne!(a[arrives][0], b[arrives][0], "once it has arrived the reading is used");
        let last = arrives + cfg.horizon;
        assert_ne!(a[last][0], b[last][0]);
        assert_eq!(a[last + 1], b[last + 1], "and it leaves the window after K + 1 frames");
    }
}

#[test]
fn missing_and_non_finite_readings_contribute_nothing() {
    let mut e = Ewrc::new(EwrcConfig::default()).expect("config");
    for _ in 0..10 {
        e.update_frame([1.0, 2.0, 3.0], None).expect("update");
    }
    assert_eq!(e.correct(), [1.0, 2.0, 3.0]);
    e.update_frame([1.0, 2.0, 3.0], Some([f64::NAN, 0.0, 0.0])).expect("update");
    assert_eq!(e.correction(), [0.0; 3]);
    assert!(matches!(
        e.update_frame([f64::INFINITY, 0.0, 0.0], None),
        Err(FfpmError::Shape { .. })
    ));
    assert_eq!(e.frames(), 11);
    e.reset();
    assert_eq!((e.frames(), e.correct()), (0, [0.0; 3]));
}

/// Truth at 200 Hz; FFPM at 50 Hz lagging by `lag` frames, with uniform noise and a per-axis
/// bias; F/T readings with small noise. Returns (frame-rate FFPM, F/T readings).
fn lagging_ffpm(lag: f64, bias: [f64; 3], frames: usize) -> (Vec<[f64; 3]>, Vec<Option<[f64; 3]>>) {
    let mut rng = Rng::new(42);
    let mut noise =
        |sigma: f64| [0, 1, 2].map(|_| sigma * ((rng.next_u64() % 20001) as f64 / 10000.0 - 1.0));
    let mut fp = Vec::with_capacity(frames);
    let mut fr = Vec::with_capacity(frames);
    for t in 0..frames {
        let (n, f) = (noise(0.08), truth(t as f64 - lag));
        fp.push([0, 1, 2].map(|i| f[i] + bias[i] + n[i]));
        let (n, f) = (noise(0.01), truth(t as f64));
        fr.push(Some([0, 1, 2].map(|i| f[i] + n[i])));
    }
    (fp, fr)
}

/// MAE against the truth over every 200 Hz control tick from frame 10 on.
fn tick_mae(frames: usize, preds: &dyn Fn(usize, usize) -> [f64; 3]) -> f64 {
    let (mut sum, mut count) = (0.0, 0);
    for t in 10..frames {
        for p in 0..TICKS {
            let want = truth(t as f64 + p as f64 / TICKS as f64);
            let got = preds(t, p);
            sum += (0..3).map(|i| (got[i] - want[i]).abs()).sum::<f64>();
            count += 3;
        }
    }
    sum / count as f64
}

#[test]
fn printed_vs_consistent_on_a_lagging_noisy_ffpm() {
    let frames = 1500;
    let scenarios =
        [("lag 2 frames + bias", [0.1, -0.1, 0.2]), ("lag 2 frames, no bias", [0.0; 3])];
    for (name, bias) in scenarios {
        let (fp, fr) = lagging_ffpm(2.0, bias, frames);
        let hold = run(EwrcConfig::default(), &fp, &fr);
        println!("{name}: MAE over 200 Hz ticks (1 Hz sinusoids, noise 0.08 N), default alpha {}, default beta {}", EwrcConfig::default().alpha, EwrcConfig::default().beta);
        println!("  raw FFPM F_p held   {:.4} N", tick_mae(frames, &|t, _| fp[t]));
        println!("  F_c (Eq. 14) held   {:.4} N", tick_mae(frames, &|t, _| hold[t][0]));
        let mut results = Vec::new();
        // The grid always holds the default beta, whatever it is set to.
        let mut betas = vec![0.2, 0.5, 0.8, 0.85, 0.9, 0.95];
        if !betas.contains(&EwrcConfig::default().beta) {
            betas.push(EwrcConfig::default().beta);
        }
        for beta in betas {
            let c = run(EwrcConfig { beta, ..EwrcConfig::default() }, &fp, &fr);
            let p = run(EwrcConfig { beta, ..printed() }, &fp, &fr);
            let (mc, mp) = (tick_mae(frames, &|t, j| c[t][j]), tick_mae(frames, &|t, j| p[t][j]));
            println!("  beta = {beta:<4}  consistent {mc:.4} N   printed {mp:.4} N");
            results.push((beta, mc, mp));
        }
        let mae_fp = tick_mae(frames, &|t, _| fp[t]);
        let mae_hold = tick_mae(frames, &|t, _| hold[t][0]);
        assert!(mae_hold < mae_fp, "Eq. 14 improves on the raw FFPM");
        for &(beta, mc, mp) in &results {
            assert!(mc < mp, "{name}, beta = {beta}: the consistent form beats the printed one");
        }
        let default_beta = EwrcConfig::default().beta;
        let (_, mc, _) =
            results.iter().copied().find(|r| r.0 == default_beta).unwrap_or((0.0, f64::NAN, 0.0));
        assert!(mc < mae_fp, "{name}: with the default beta, prediction beats the raw FFPM");
        assert!(
            mc < 1.1 * mae_hold,
            "{name}: with the default beta, prediction stays within 10 % of holding F_c"
        );
    }
}

#[test]
fn config_validation_names_the_field() {
    assert!(EwrcConfig::default().validate().is_ok());
    let bad = [
        (EwrcConfig { alpha: 1.0, ..Default::default() }, "alpha"),
        (EwrcConfig { alpha: f64::NAN, ..Default::default() }, "alpha"),
        (EwrcConfig { beta: -0.1, ..Default::default() }, "beta"),
        (EwrcConfig { delay_frames: 0, ..Default::default() }, "delay_frames"),
        (EwrcConfig { horizon: usize::MAX, ..Default::default() }, "horizon"),
    ];
    for (cfg, name) in bad {
        match Ewrc::new(cfg) {
            Err(FfpmError::Config { field, message }) => {
                assert_eq!(field, name);
                println!("{field}: {message}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    let cfg: EwrcConfig =
        serde_json::from_str(r#"{"alpha": 0.7, "printed_form": true}"#).expect("json");
    assert_eq!(cfg, EwrcConfig { alpha: 0.7, printed_form: true, ..Default::default() });
    assert!(serde_json::from_str::<EwrcConfig>(r#"{"alpah": 0.7}"#).is_err());
}

#[test]
fn series_functions_run_the_same_ewrc_as_the_env() {
    let (fp, fr) = lagging_ffpm(2.0, [0.1, -0.1, 0.2], 80);
    let fr: Vec<[f64; 3]> = fr.into_iter().map(|r| r.expect("reading")).collect();
    let cfg = EwrcConfig { alpha: 0.7, horizon: 3, ..EwrcConfig::default() };
    let d = cfg.delay_frames;
    // Frame t receives the reading of frame t − d; the series function takes them as arrived.
    let arrived: Vec<[f64; 3]> = (0..fp.len()).map(|t| fr[t.saturating_sub(d)]).collect();
    let stepped = run(cfg, &fp, &fr.iter().copied().map(Some).collect::<Vec<_>>());
    let series = correct_frames(&fp, &arrived, &cfg).expect("series");
    let mut e = Ewrc::new(cfg).expect("config");
    for (t, (fc, s)) in series.iter().enumerate() {
        e.update_frame(fp[t], Some(arrived[t])).expect("update");
        assert_eq!((*fc, *s), (e.correct(), e.correction()), "frame {t}");
        assert_eq!(*fc, stepped[t][0], "frame {t}: F_c as the stepped EWRC gives it");
    }
    // At control rate: a frame every TICKS rows, predictions in between.
    let rows = fp.len() * TICKS;
    let ticked: Vec<bool> = (0..rows).map(|i| i % TICKS == 0).collect();
    let held: Vec<[f64; 3]> = (0..rows).map(|i| fp[i / TICKS]).collect();
    let handed: Vec<[f64; 3]> = (0..rows).map(|i| arrived[i / TICKS]).collect();
    let out = observe_rows(&ticked, &held, &handed, &cfg).expect("rows");
    for (i, est) in out.iter().enumerate() {
        assert_eq!(*est, stepped[i / TICKS][i % TICKS], "row {i}");
    }
    // Shapes, the reset frame and bad settings are errors.
    assert!(matches!(correct_frames(&fp, &arrived[1..], &cfg), Err(FfpmError::Shape { .. })));
    let mut late = ticked.clone();
    late[0] = false;
    assert!(matches!(observe_rows(&late, &held, &handed, &cfg), Err(FfpmError::Shape { .. })));
    let bad = EwrcConfig { alpha: 1.5, ..cfg };
    assert!(matches!(
        correct_frames(&fp, &arrived, &bad),
        Err(FfpmError::Config { field, .. }) if field == "alpha"
    ));
}

#[test]
fn alpha_near_0_8_removes_a_constant_bias() {
    let fr: Vec<[f64; 3]> = (0..200).map(|t| truth(t as f64)).collect();
    let fp: Vec<[f64; 3]> = fr.iter().map(|f| f.map(|v| v + 0.5)).collect();
    let d = EwrcConfig::default().delay_frames;
    let arrived: Vec<[f64; 3]> = (0..fp.len()).map(|t| fr[t.saturating_sub(d)]).collect();
    let mae = |alpha: f64| {
        let cfg = EwrcConfig { alpha, ..EwrcConfig::default() };
        let out = correct_frames(&fp, &arrived, &cfg).expect("series");
        let warm = cfg.delay_frames + cfg.horizon;
        (warm..fp.len()).map(|t| max_abs_diff(out[t].0, fr[t])).sum::<f64>()
            / (fp.len() - warm) as f64
    };
    let alphas: Vec<f64> = (1..20).map(|i| f64::from(i) * 0.05).collect();
    let best = alphas.iter().copied().min_by(|a, b| mae(*a).total_cmp(&mae(*b)));
    let best = best.expect("a grid");
    println!("bias data: best alpha {best:.2}, MAE {:.4} N", mae(best));
    assert!((best - 0.8).abs() < 0.051, "sum of alpha^k, k = 4..6, is 1 near alpha = 0.8");
    assert!(mae(best) < 0.01 * 0.5, "the bias is removed");
}
