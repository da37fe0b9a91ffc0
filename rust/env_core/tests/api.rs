//! Determinism, config validation, the camera inside the scene, the task and the VecEnv.

use env_core::config::{SceneConfig, TrajectoryKind};
use env_core::recorder::{record_episode, RecordOptions};
use env_core::{
    ActionMode, EnvError, Episode, ExternalEstimator, ForceSource, Scene, StepRows, TaskConfig,
    VecEnv, OBS_DIM,
};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// An episode of the default scene and task.
fn episode(source: ForceSource, mode: ActionMode) -> Episode {
    Episode::new(SceneConfig::default(), TaskConfig::default(), source, mode).expect("episode")
}

/// `n` episodes of the default scene and task, stepped together on `threads` workers.
fn vec_env(n: usize, source: ForceSource, mode: ActionMode, threads: usize) -> VecEnv {
    VecEnv::new(n, SceneConfig::default(), TaskConfig::default(), source, mode, threads)
        .expect("vec env")
}

/// A trajectory's every number, as bits.
fn rollout_bits(seed: u64, cfg: SceneConfig) -> (Vec<u64>, Vec<u8>) {
    let mut s = Scene::new(cfg).expect("scene");
    s.reset(seed, 2.0).expect("reset");
    let mut out = Vec::new();
    let mut images = Vec::new();
    for k in 0..300 {
        let o = s.step(0.004 * ((k as f64) * 0.05).sin()).expect("step");
        out.extend(bits(&o.wrench_true));
        out.extend(bits(&o.wrench_measured));
        out.extend(bits(&o.position_m));
        if o.camera_ticked {
            images.extend_from_slice(s.image());
        }
    }
    (out, images)
}

#[test]
fn same_seed_gives_bit_identical_trajectories_and_images() {
    let mut cfg = SceneConfig::default();
    cfg.trajectory.speed_mm_s = 150.0;
    cfg.plate.surface_seed = None; // a new plate per seed: regenerated in reset
    let a = rollout_bits(5, cfg.clone());
    let b = rollout_bits(5, cfg.clone());
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    let c = rollout_bits(6, cfg);
    assert_ne!(a.0, c.0, "a different seed must give a different run");
}

#[test]
fn rendering_never_changes_the_physics() {
    // Sliding fast with the force varying, so skin points leave contact and relax (their decay
    // is applied lazily, and a rendered frame must not change that state or its rounding).
    let run = |render: bool| {
        let mut cfg = SceneConfig::default();
        cfg.trajectory.speed_mm_s = 100.0;
        let mut s = Scene::new(cfg).expect("scene");
        s.set_render_camera(render);
        s.reset(1, 2.0).expect("reset");
        (0..600)
            .flat_map(|k| {
                let v = 0.004 * (k as f64 * 0.05).sin();
                bits(&s.step(v).expect("step").wrench_true)
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(true), run(false));
}

/// A field's dotted name and a change that makes it invalid.
type BreakCase = (&'static str, Box<dyn Fn(&mut SceneConfig)>);

#[test]
fn config_errors_name_the_field() {
    let cases: Vec<BreakCase> = vec![
        ("plate.roughness_rms_m", Box::new(|c| c.plate.roughness_rms_m = 1e-3)),
        ("plate.cell_m", Box::new(|c| c.plate.cell_m = 0.0)),
        ("plate.length_m", Box::new(|c| c.plate.length_m = f64::NAN)),
        ("nuts.across_flats_m", Box::new(|c| c.nuts.across_flats_m = -1.0)),
        ("nuts.nuts[1].position_m[0]", Box::new(|c| c.nuts.nuts[1].position_m[0] = 5.0)),
        ("trajectory.speed_mm_s", Box::new(|c| c.trajectory.speed_mm_s = 0.5)),
        ("trajectory.speed_mm_s", Box::new(|c| c.trajectory.speed_mm_s = 301.0)),
        ("trajectory.line_length_m", Box::new(|c| c.trajectory.line_length_m = 0.6)),
        (
            "trajectory.circle_radius_m",
            Box::new(|c| {
                c.trajectory.kind = TrajectoryKind::Circle;
                c.trajectory.circle_radius_m = 0.07;
            }),
        ),
        ("tactip.dome_radius_m", Box::new(|c| c.tactip.dome_radius_m = 1.0)),
        ("tactip.friction.mu_static", Box::new(|c| c.tactip.friction.mu_static = 0.1)),
        ("tactip.relax_share", Box::new(|c| c.tactip.relax_share = 1.0)),
        ("robot.time_constant_s", Box::new(|c| c.robot.time_constant_s = -0.1)),
        ("robot.latency_ticks", Box::new(|c| c.robot.latency_ticks = 100)),
        ("ft.bandwidth_hz", Box::new(|c| c.ft.bandwidth_hz = 5000.0)),
        ("ft.delay_camera_frames", Box::new(|c| c.ft.delay_camera_frames = 99)),
        ("camera.width_px", Box::new(|c| c.camera.width_px = 16)),
        ("camera.height_px", Box::new(|c| c.camera.height_px = 512)),
        ("rates.control_hz", Box::new(|c| c.rates.control_hz = 300)),
        ("rates.camera_hz", Box::new(|c| c.rates.camera_hz = 30)),
    ];
    for (field, break_it) in cases {
        let mut cfg = SceneConfig::default();
        break_it(&mut cfg);
        match Scene::new(cfg) {
            Err(EnvError::Config(e)) => assert_eq!(e.field, field, "{e}"),
            other => panic!("{field}: expected a config error, got {other:?}"),
        }
    }
    let bad_json = SceneConfig::from_json(r#"{"camera": {"width_px": 64, "colour": true}}"#);
    assert!(
        matches!(bad_json, Err(EnvError::Config(ref e)) if e.message.contains("colour")),
        "{bad_json:?}"
    );
    let round = SceneConfig::from_json(&SceneConfig::default().to_json()).expect("round trip");
    assert_eq!(round, SceneConfig::default());
    let task = TaskConfig { desired_force_n: 50.0, ..TaskConfig::default() };
    match Episode::new(SceneConfig::default(), task, ForceSource::Oracle, ActionMode::Velocity) {
        Err(EnvError::Config(e)) => assert_eq!(e.field, "task.desired_force_n"),
        other => panic!("expected a task config error, got {other:?}"),
    }
}

/// Share of pixel values that changed by more than 25 grey levels (> 10 σ of the sensor noise).
fn changed_share(a: &[u8], b: &[u8]) -> f64 {
    a.iter().zip(b).filter(|(x, y)| (**x as i32 - **y as i32).abs() > 25).count() as f64
        / a.len() as f64
}

#[test]
fn camera_frames_follow_force_and_slip_and_rest_is_stable() {
    let mut cfg = SceneConfig::default();
    cfg.nuts.nuts.clear();
    cfg.trajectory.speed_mm_s = 1.0;
    cfg.trajectory.ramp_s = 2.0;
    let frame_after = |force: f64, steps: usize, cfg: &SceneConfig| {
        let mut s = Scene::new(cfg.clone()).expect("scene");
        s.reset(9, force).expect("reset");
        for _ in 0..steps {
            s.step(0.0).expect("step");
        }
        s.image().to_vec()
    };
    // At rest: two frames 0.2 s apart differ by sensor noise only.
    let mut s = Scene::new(cfg.clone()).expect("scene");
    s.reset(9, 1.0).expect("reset");
    let first = s.image().to_vec();
    for _ in 0..40 {
        s.step(0.0).expect("step");
    }
    let rest = changed_share(&first, s.image());
    let light = changed_share(&frame_after(0.5, 4, &cfg), &frame_after(0.5, 8, &cfg));
    let pressed = changed_share(&frame_after(0.5, 4, &cfg), &frame_after(4.0, 4, &cfg));
    let mut fast = cfg.clone();
    fast.trajectory.speed_mm_s = 150.0;
    fast.trajectory.ramp_s = 0.0;
    let sliding = changed_share(&frame_after(2.0, 4, &cfg), &frame_after(2.0, 4, &fast));
    println!("share of pixels changed: rest {rest:.4}, rest later {light:.4}, 0.5→4 N {pressed:.4}, static→sliding {sliding:.4}");
    assert!(rest < 0.001 && light < 0.001, "a frame at rest is not stable ({rest}, {light})");
    assert!(pressed > 0.01, "pressing harder barely changes the image ({pressed})");
    assert!(sliding > 0.01, "sliding barely changes the image ({sliding})");
}

#[test]
fn nan_action_is_an_error_and_changes_nothing() {
    let mut e = episode(ForceSource::Ft, ActionMode::Velocity);
    assert!(matches!(e.step(0.0), Err(EnvError::NeedsReset)));
    e.reset(1).expect("reset");
    let before = *e.last();
    assert!(matches!(e.step(f64::NAN), Err(EnvError::InvalidAction(_))));
    assert!(matches!(e.step(f64::INFINITY), Err(EnvError::InvalidAction(_))));
    assert_eq!(*e.last(), before);
    let mut obs = [0.0; OBS_DIM];
    e.observation(&mut obs).expect("obs");
    assert!(e.observation(&mut [0.0; 3]).is_err());
    assert!((obs[2] - 2.0).abs() < 0.2, "starts pressed to about 2 N: {obs:?}");
}

#[test]
fn vec_env_rows_equal_single_envs() {
    let n = 4;
    let mut v = vec_env(n, ForceSource::Ft, ActionMode::Residual, 2);
    let mut singles: Vec<Episode> =
        (0..n).map(|_| episode(ForceSource::Ft, ActionMode::Residual)).collect();
    for (i, e) in singles.iter_mut().enumerate() {
        v.reset_one(i, 100 + i as u64).expect("reset");
        e.reset(100 + i as u64).expect("reset");
    }
    let mut rows = StepRows::new(n).expect("rows");
    for k in 0..50 {
        let actions: Vec<f64> = (0..n).map(|i| 0.3 * ((k + i) as f64 * 0.2).sin()).collect();
        v.step(&actions, &mut rows).expect("vec step");
        for (i, e) in singles.iter_mut().enumerate() {
            let t = e.step(actions[i]).expect("step");
            let mut o = [0.0; OBS_DIM];
            e.observation(&mut o).expect("obs");
            assert_eq!(bits(&o), bits(rows.obs_row(i)), "obs row {i} at step {k}");
            assert_eq!(t.reward.to_bits(), rows.reward[i].to_bits());
            assert_eq!(t, *v.envs()[i].last(), "transition {i} at step {k}");
        }
    }
    let bad = vec![f64::NAN; n];
    assert!(matches!(v.step(&bad, &mut rows), Err(EnvError::InvalidAction(_))));
    let mut short = StepRows::new(3).expect("rows");
    assert!(matches!(v.step(&[0.0; 4], &mut short), Err(EnvError::BufferShape { .. })));
}

#[test]
fn recorder_covers_the_force_range_with_frames_at_camera_rate() {
    let mut cfg = SceneConfig::default();
    cfg.trajectory.speed_mm_s = 100.0;
    let ep = record_episode(cfg.clone(), 4, &RecordOptions::default()).expect("record");
    let fz: Vec<f64> = ep.force_true.iter().map(|f| f[2]).collect();
    let (lo, hi) =
        (fz.iter().copied().fold(f64::MAX, f64::min), fz.iter().copied().fold(0.0, f64::max));
    println!("{} frames, Fz {lo:.2}..{hi:.2} N", ep.len());
    assert_eq!(ep.frames.len(), ep.len() * 3 * ep.height * ep.width);
    assert!(ep.time_s.windows(2).all(|w| (w[1] - w[0] - 0.02).abs() < 1e-9), "frames not at 50 Hz");
    assert!(lo < 1.5 && hi > 4.0, "force range {lo}..{hi} N too narrow");
    assert!(ep.in_nut_region.iter().any(|&b| b), "no nut crossing on the line");
    let again = record_episode(cfg, 4, &RecordOptions::default()).expect("record");
    assert_eq!(ep.frames, again.frames);
}

/// Reports, per env, the F/T force of its last frame plus the frame's mean grey level / 1000.
struct EchoEstimator {
    last: Vec<Option<[f64; 3]>>,
    calls: usize,
    frame_len: usize,
}

impl ExternalEstimator for EchoEstimator {
    fn observe(&mut self, ids: &[usize], frames: &[u8], ft: &[[f64; 3]]) -> Result<(), String> {
        self.calls += 1;
        if frames.len() != ids.len() * self.frame_len || ft.len() != ids.len() {
            return Err(format!(
                "{} ids, {} bytes, {} readings",
                ids.len(),
                frames.len(),
                ft.len()
            ));
        }
        for (k, &i) in ids.iter().enumerate() {
            let f = &frames[k * self.frame_len..(k + 1) * self.frame_len];
            let grey = f.iter().map(|&b| b as f64).sum::<f64>() / f.len() as f64 / 1000.0;
            self.last[i] = Some([ft[k][0], ft[k][1], ft[k][2] + grey]);
        }
        Ok(())
    }
    fn estimate(&self, env: usize) -> Option<[f64; 3]> {
        self.last[env]
    }
    fn reset_env(&mut self, env: usize) -> Result<(), String> {
        self.last[env] = None;
        Ok(())
    }
}

#[test]
fn external_estimates_reach_the_observation_once_per_frame() {
    let n = 3;
    let mut v = vec_env(n, ForceSource::External, ActionMode::Velocity, 1);
    for e in v.envs_mut() {
        e.set_render_camera(true);
    }
    let mut est = EchoEstimator { last: vec![None; n], calls: 0, frame_len: 3 * 64 * 64 };
    let mut scratch = env_core::EstimateScratch::default();
    for i in 0..n {
        let t = v.reset_one_with(i, i as u64, &mut est).expect("reset");
        assert!(
            t.force_estimate[2] > 1.5,
            "the reset frame starts the estimator: {:?}",
            t.force_estimate
        );
    }
    let mut rows = StepRows::new(n).expect("rows");
    for step in 1..=12 {
        v.step(&vec![0.0; n], &mut rows).expect("step");
        v.update_estimates(&mut est, &mut scratch, &mut rows.obs).expect("estimates");
        for i in 0..n {
            let want = est.estimate(i).expect("estimate");
            assert_eq!(
                rows.obs_row(i)[2].to_bits(),
                want[2].to_bits(),
                "obs row {i} carries the estimate"
            );
            assert_eq!(v.envs()[i].last().force_estimate, want);
            let ticked = v.envs()[i].last().scene.camera_ticked;
            assert_eq!(ticked, step % 4 == 0, "camera ticks every 4th control step");
            if ticked {
                let m = v.envs()[i].last().scene.wrench_measured;
                assert!(
                    (want[0] - m[0]).abs() < 1e-12,
                    "the delayed F/T reading is passed with the frame"
                );
            }
        }
    }
    assert_eq!(est.calls, n + 12, "one batched call per step, one per reset");
}

#[test]
fn an_early_end_costs_the_unfinished_track_and_a_finished_track_nothing() {
    // Lift off at full speed: contact is lost, and after 0.5 s the episode terminates.
    let mut e = episode(ForceSource::Oracle, ActionMode::Velocity);
    e.reset(0).expect("reset");
    let dt = e.scene().config().rates.control_dt();
    let duration = e.scene().trajectory().duration_s();
    let t = loop {
        let t = e.step(1.0).expect("step");
        if t.terminated || t.truncated {
            break t;
        }
        assert_eq!(t.reward_unfinished, 0.0);
    };
    assert!(t.terminated, "lifting off must terminate the episode");
    let left = ((duration - t.scene.time_s) / dt).ceil();
    assert!(left > 100.0, "the test needs most of the track left, {left} steps");
    let expected = -TaskConfig::default().unfinished_step_penalty * left;
    assert!((t.reward_unfinished - expected).abs() < 1e-9, "{} vs {expected}", t.reward_unfinished);
    assert!(
        (t.reward
            - (t.reward_tracking + t.reward_contact_loss + t.reward_safety + t.reward_unfinished))
            .abs()
            < 1e-12
    );
    // Riding out the rest out of contact would have cost at least as much as ending early.
    let per_step_out_of_contact = -(1.0 + TaskConfig::default().contact_loss_penalty);
    assert!(t.reward_unfinished <= per_step_out_of_contact * left + 1e-9);

    // A completed track (PID-VA on the true force) truncates with no such penalty.
    let mut e = episode(ForceSource::Oracle, ActionMode::Residual);
    e.reset(0).expect("reset");
    let t = loop {
        let t = e.step(0.0).expect("step");
        if t.terminated || t.truncated {
            break t;
        }
    };
    assert!(t.truncated && !t.terminated);
    assert_eq!(t.reward_unfinished, 0.0);
}

#[test]
fn scenes_of_one_plate_config_share_its_heightfield() {
    use env_core::plate::Plate;
    use rand::SeedableRng;
    let a = Scene::new(SceneConfig::default()).expect("scene");
    let b = Scene::new(SceneConfig::default()).expect("scene");
    assert!(a.plate().shares_heights_with(b.plate()), "one heightfield for one plate config");
    let mut other = SceneConfig::default();
    other.plate.surface_seed = Some(1);
    let c = Scene::new(other).expect("scene");
    assert!(!a.plate().shares_heights_with(c.plate()), "another seed is another plate");
    // The shared plate is bit for bit the one `generate` makes from its seed.
    let cfg = SceneConfig::default().plate;
    let fresh =
        Plate::generate(&cfg, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0)).expect("plate");
    assert_eq!(bits(fresh.shape().heights().data()), bits(a.plate().shape().heights().data()));
    assert_eq!(fresh.max_height_m().to_bits(), a.plate().max_height_m().to_bits());
}
