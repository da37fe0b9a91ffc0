//! The visible skin's memory (`skin_memory.rs`): hysteresis at equal force, relaxation over the
//! longest time constant, creep with slip distance, bounded seeded drift, pins that lag the skin,
//! and a force side that no visible setting can move.

use env_core::config::{PlateConfig, PronyBranch, SceneConfig, TactipConfig};
use env_core::plate::Plate;
use env_core::skin_memory::VisibleSkin;
use env_core::tactip::Tactip;
use env_core::Scene;

const DT: f64 = 1e-3;

/// The `tactip-v2` skin (memory, lagging pins, gel drift), which the default leaves off.
fn v2() -> TactipConfig {
    SceneConfig::default().with_sensor("tactip-v2").expect("preset").tactip
}

/// A skin with only the memory under test switched on (no follower, no drift, no creep).
fn quiet() -> TactipConfig {
    let mut c = v2();
    c.skin_memory.pin_natural_hz = 0.0;
    c.skin_memory.shear_creep_share = 0.0;
    c.drift.temperature_std_k = 0.0;
    c
}

fn visible(skin: &mut VisibleSkin, now: u64) -> f64 {
    skin.depths_now(now, &[now])[0]
}

/// A quick press into a flat, smooth plate (to 3.6 N) and back: for forces of 0.5, 1 and 2 N,
/// the pins' mean inward shift on the way back up over that on the way down.
fn unload_over_load_shift(cfg: &TactipConfig) -> Vec<f64> {
    let pc = PlateConfig { roughness_rms_m: 0.0, pore_density_per_m2: 0.0, ..Default::default() };
    let plate = Plate::shared(&pc, 0).expect("plate");
    let mut t = Tactip::new(cfg, DT);
    let ground = plate.surface_at(0.0, 0.0).expect("surface").height_m;
    t.reset([0.0, 0.0, ground + 1e-3], &plate, &[], 0);
    let mut pins = vec![[0.0; 3]; t.num_pins()];
    t.pin_positions(&mut pins);
    let rest = pins.clone();
    let ticks = 300; // 0.3 s down and 0.3 s back, a nut crossing at about 60 mm/s
    let mut trace = Vec::new(); // (force, mean inward pin shift, loading)
    for k in 0..=2 * ticks {
        let depth = 2.5e-3 * (1.0 - ((k as f64 / ticks as f64) - 1.0).abs());
        let c = t.tick([0.0, 0.0, ground - depth + 1e-9], [0.0; 3], &plate, &[]);
        if k % 10 == 0 {
            t.pin_positions(&mut pins);
            let shift: f64 = pins.iter().zip(&rest).map(|(p, r)| (r[2] - p[2]).abs()).sum();
            trace.push((c.wrench[2], shift / pins.len() as f64, k <= ticks));
        }
    }
    let at = |f: f64, loading: bool| {
        let side = trace.iter().filter(|x| x.2 == loading);
        side.min_by(|a, b| (a.0 - f).abs().total_cmp(&(b.0 - f).abs())).map(|x| x.1).expect("f")
    };
    [0.5, 1.0, 2.0].iter().map(|&f| at(f, false) / at(f, true)).collect()
}

#[test]
fn loading_and_unloading_frames_differ_at_equal_force() {
    // The force side's own relaxation already makes an unloading frame a little deeper at
    // equal force; the gel's slow recovery must add clearly to that.
    let mut off = quiet();
    off.skin_memory.branches.clear();
    off.skin_memory.unload_slowdown = 1.0;
    let (with, without) = (unload_over_load_shift(&quiet()), unload_over_load_shift(&off));
    for (w, o) in with.iter().zip(&without) {
        assert!(
            *w > 1.05 * o && *w > 1.1,
            "unloading / loading shift {w} with memory, {o} without"
        );
    }
}

#[test]
fn visible_skin_relaxes_to_rest_over_its_longest_time_constant() {
    let cfg = quiet();
    let mut skin = VisibleSkin::new(&cfg, 1, 1, DT);
    skin.settle_point(0, 1e-3);
    let slowest = cfg.skin_memory.branches.iter().map(|b| b.time_s).fold(0.0, f64::max);
    let unload = slowest * cfg.skin_memory.unload_slowdown;
    let slow_share =
        cfg.skin_memory.branches.iter().find(|b| b.time_s == slowest).expect("slowest").share;
    let mut now = 0;
    let mut step = |skin: &mut VisibleSkin, seconds: f64| {
        for _ in 0..(seconds / DT) as u64 {
            skin.follow(0, -1.0);
            now += 1;
        }
        visible(skin, now)
    };
    // After one recovery time of the slowest branch, that branch still holds its part.
    let held = step(&mut skin, unload);
    let want = slow_share * 1e-3 * (-1.0f64).exp();
    assert!((held - want).abs() < 0.2 * want, "after {unload} s: {held:e} m, slow branch {want:e}");
    // After 8 of them the skin is back at rest.
    let gone = step(&mut skin, 7.0 * unload);
    assert!(gone < 1e-3 * 1e-3, "after {} s the skin still shows {gone:e} m", 8.0 * unload);
}

#[test]
fn lazy_decay_equals_tick_by_tick_recovery() {
    let cfg = quiet();
    let (mut a, mut b) = (VisibleSkin::new(&cfg, 1, 1, DT), VisibleSkin::new(&cfg, 1, 1, DT));
    for s in [&mut a, &mut b] {
        for _ in 0..200 {
            s.follow(0, 1.5e-3);
        }
    }
    for _ in 0..700 {
        a.follow(0, -1.0);
    }
    b.decay(0, 700);
    let (va, vb) = (visible(&mut a, 0), visible(&mut b, 0));
    assert!((va - vb).abs() <= 1e-12 * va, "ticked {va:e} vs lazy {vb:e}");
    // And reading a lazily decayed point (a stamp 700 ticks old) gives the same again.
    let mut c = VisibleSkin::new(&cfg, 1, 1, DT);
    for _ in 0..200 {
        c.follow(0, 1.5e-3);
    }
    let vc = c.depths_now(700, &[0])[0];
    assert!((va - vc).abs() <= 1e-12 * va, "ticked {va:e} vs read-lazily {vc:e}");
}

#[test]
fn loading_is_faster_than_recovery() {
    let mut cfg = quiet();
    cfg.skin_memory.branches = vec![PronyBranch { share: 0.6, time_s: 0.2 }];
    let mut skin = VisibleSkin::new(&cfg, 1, 1, DT);
    for _ in 0..200 {
        skin.follow(0, 1e-3);
    }
    let loaded = visible(&mut skin, 0);
    for _ in 0..200 {
        skin.follow(0, 0.0);
    }
    let recovered = 1e-3 - (loaded - visible(&mut skin, 0));
    // Same 0.2 s each way: the skin climbed further towards 1 mm than it fell back.
    assert!(loaded > 0.5e-3 && recovered < loaded, "loaded {loaded:e}, recovered to {recovered:e}");
}

#[test]
fn shear_creep_grows_with_slip_distance_and_not_in_stick() {
    let mut cfg = v2();
    cfg.drift.temperature_std_k = 0.0;
    let shear = [1e-3, 0.0];
    let mut slipping = VisibleSkin::new(&cfg, 1, 1, DT);
    let mut sticking = VisibleSkin::new(&cfg, 1, 1, DT);
    let mut last = 0.0;
    for k in 1..=400 {
        slipping.follow_shear(shear, 0.02);
        sticking.follow_shear(shear, 0.0);
        if k % 100 == 0 {
            let s = slipping.visible_shear_m()[0];
            assert!(s > last, "creep did not grow with slip distance: {s:e} after {last:e}");
            last = s;
        }
    }
    let stick = sticking.visible_shear_m()[0];
    assert!((stick - 1e-3).abs() < 1e-6, "in stick the pins show the elastic shear: {stick:e}");
    let creep = last - stick;
    let cap = cfg.skin_memory.shear_creep_share * 1e-3;
    assert!(creep > 0.5 * cap && creep <= cap, "creep {creep:e} after 8 mm of slip, cap {cap:e}");
}

#[test]
fn pins_lag_the_skin_then_settle() {
    let mut cfg = v2();
    cfg.drift.temperature_std_k = 0.0;
    let hz = cfg.skin_memory.pin_natural_hz;
    let mut skin = VisibleSkin::new(&cfg, 1, 1, DT);
    skin.reset(0, 0);
    let mut p = [[0.0; 3]];
    skin.settle_pins(0, &mut p);
    // The skin jumps 1 mm between frames: one frame later the pin is well short of it.
    let mut first = [[1e-3, 0.0, 0.0]];
    skin.settle_pins(20, &mut first);
    assert!(first[0][0] > 0.0 && first[0][0] < 0.9e-3, "after one frame: {:e}", first[0][0]);
    let mut peak: f64 = 0.0;
    let mut x = [[0.0; 3]];
    for k in 2..=50 {
        x = [[1e-3, 0.0, 0.0]];
        skin.settle_pins(20 * k, &mut x);
        peak = peak.max(x[0][0]);
    }
    assert!((x[0][0] - 1e-3).abs() < 1e-6, "after 1 s at {hz} Hz: {:e}", x[0][0]);
    assert!(peak > 1e-3, "an under-damped follower overshoots");
    // A second read at the same tick changes nothing.
    let mut again = [[1e-3, 0.0, 0.0]];
    skin.settle_pins(1000, &mut again);
    assert_eq!(again[0][0].to_bits(), x[0][0].to_bits());
}

#[test]
fn drift_is_bounded_seeded_and_moves_the_visible_gain() {
    let cfg = v2();
    let d = &cfg.drift;
    let walk = |seed: u64| {
        let mut skin = VisibleSkin::new(&cfg, 1, 1, DT);
        skin.reset(seed, 0);
        let mut out = vec![skin.drift().temperature_offset_k];
        for k in 1..=2000u64 {
            let mut p = [[1e-3, 0.0, 0.0]];
            skin.settle_pins(k * 1000, &mut p); // one frame a second for 2000 s
            let g = skin.drift();
            assert_eq!(g.visible_gain, 1.0 + d.gain_per_k * g.temperature_offset_k);
            out.push(g.temperature_offset_k);
        }
        out
    };
    let a = walk(3);
    assert!(a.iter().all(|t| t.abs() <= d.temperature_bound_k));
    let std = (a.iter().map(|t| t * t).sum::<f64>() / a.len() as f64).sqrt();
    assert!((std - d.temperature_std_k).abs() < 0.4 * d.temperature_std_k, "std {std} K");
    // Slow: neighbouring frames a second apart move far less than the walk's spread.
    let step = (a.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
    assert!(step < 0.5 * std, "a 1 s step of {step} K is not a slow drift");
    assert_eq!(a, walk(3));
    assert_ne!(a, walk(4));
}

#[test]
fn no_visible_setting_changes_the_force_side() {
    let run = |cfg: SceneConfig| {
        let mut s = Scene::new(cfg).expect("scene");
        s.reset(9, 2.0).expect("reset");
        let mut forces = Vec::new();
        let mut images = Vec::new();
        for k in 0..400 {
            let o = s.step(0.004 * (k as f64 * 0.05).sin()).expect("step");
            forces.extend(o.wrench_true.iter().chain(&o.wrench_measured).map(|x| x.to_bits()));
            if o.camera_ticked {
                images.extend_from_slice(s.image());
            }
        }
        (forces, images)
    };
    let mut off = SceneConfig::default();
    off.trajectory.speed_mm_s = 150.0;
    let reference = run(off.clone());
    for build in ["tactip-v2", "tactip-v3"] {
        let a = run(off.clone().with_sensor(build).expect("preset"));
        assert_eq!(a.0, reference.0, "{build}: the skin's memory moved the force or the F/T");
        assert_ne!(a.1, reference.1, "{build}: the skin's memory did not change the images");
    }
}

#[test]
fn the_default_sensor_is_tactip_v1_and_presets_are_checked() {
    let v1 = SceneConfig::default().with_sensor("tactip-v1").expect("preset");
    assert_eq!(v1, SceneConfig::default(), "tactip-v1 is the default sensor");
    let v2 = SceneConfig::default().with_sensor("tactip-v2").expect("preset");
    assert!(v2.validate().is_ok());
    assert_ne!(v2.tactip.skin_memory, v1.tactip.skin_memory);
    // v3 is v2 with a slower fast visible term, and nothing else.
    let mut v3 = SceneConfig::default().with_sensor("tactip-v3").expect("preset");
    assert!(v3.validate().is_ok());
    assert_eq!((v2.tactip.skin_lag_s, v3.tactip.skin_lag_s), (0.03, 0.1));
    v3.tactip.skin_lag_s = v2.tactip.skin_lag_s;
    assert_eq!(v3, v2);
    // A preset sets the whole visible side: v1 after v3 is v1 again.
    let back = v3.with_sensor("tactip-v3").and_then(|c| c.with_sensor("tactip-v1"));
    assert_eq!(back.expect("preset"), v1);
    let err = SceneConfig::default().with_sensor("tactip-v9").expect_err("unknown build");
    assert_eq!(err.field, "sensor");
}
