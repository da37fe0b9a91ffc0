//! The bench behaves like the paper's: static press law, friction and stick-slip, the Fig. 1b
//! speed trend, nut crossings under the PID variable-admittance law, and Eq. 26's two forms.

use env_core::config::SceneConfig;
use env_core::controllers::{ForceController, VariableAdmittance, VariableAdmittanceConfig};
use env_core::{Scene, StepOutput};

fn flat_config(speed_mm_s: f64) -> SceneConfig {
    let mut c = SceneConfig::default();
    c.trajectory.speed_mm_s = speed_mm_s;
    c.nuts.nuts.clear();
    c
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn std(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Slides at a fixed commanded depth (zero normal velocity) and records steps `from..to`.
fn slide(speed_mm_s: f64, from: usize, to: usize) -> Vec<StepOutput> {
    let mut s = Scene::new(flat_config(speed_mm_s)).expect("scene");
    s.set_render_camera(false);
    s.reset(7, 2.0).expect("reset");
    (0..to).map(|_| s.step(0.0).expect("step")).skip(from).collect()
}

#[test]
fn static_press_is_monotonic_and_matches_the_law() {
    let mut s = Scene::new(flat_config(20.0)).expect("scene");
    s.set_render_camera(false);
    let law = s.tactip().static_flat_force(2.0e-3);
    assert!((law - 2.0).abs() < 1e-9, "calibration: 2 mm gives {law} N");
    let mut previous = 0.0;
    for force in [0.5, 1.0, 2.0, 4.0, 7.0, 10.0] {
        let depth = s.tactip().static_flat_depth(force);
        // Hold the press long enough for the standard linear solid to relax (5 τ).
        let mut c = flat_config(1.0);
        c.trajectory.ramp_s = 2.0;
        c.plate.roughness_rms_m = 0.0;
        c.plate.pore_density_per_m2 = 0.0;
        let mut held = Scene::new(c).expect("scene");
        held.set_render_camera(false);
        held.reset(11, force).expect("reset");
        let out = (0..40).map(|_| held.step(0.0).expect("step")).last().expect("steps");
        let fz = out.wrench_true[2];
        assert!(fz > previous, "Fz {fz} N at {depth} m is not above {previous} N");
        assert!(
            (fz - force).abs() < 0.02 * force,
            "static press of {depth} m: Fz {fz} N, law {force} N"
        );
        previous = fz;
    }
    // Smooth up to 10 N: past the first few rings of sample points the slope never jumps.
    let forces: Vec<f64> =
        (5..=60).map(|k| s.tactip().static_flat_force(k as f64 * 1e-4)).collect();
    assert!(
        forces[forces.len() - 1] > 10.0,
        "the law is only checked up to {} N",
        forces[forces.len() - 1]
    );
    for w in forces.windows(3) {
        // Rising, convex-ish, and no kink: each value within 2 % of its neighbours' mean.
        assert!(w[1] > w[0] && w[2] > w[1], "law not monotonic: {w:?}");
        let bump = (w[1] - 0.5 * (w[0] + w[2])).abs() / w[1];
        assert!(bump < 0.02, "law not smooth: {w:?} ({:.1} % bump)", bump * 100.0);
    }
}

#[test]
fn steady_sliding_tracks_kinetic_friction() {
    let cfg = SceneConfig::default().tactip.friction;
    let out = slide(150.0, 100, 350);
    let ratio: Vec<f64> =
        out.iter().map(|o| o.wrench_true[0].hypot(o.wrench_true[1]) / o.wrench_true[2]).collect();
    let v = 0.150;
    let g = cfg.mu_kinetic
        + (cfg.mu_static - cfg.mu_kinetic) * (-v / cfg.stribeck_speed_m_s).exp()
        + cfg.viscous_s_per_m * v;
    let r = mean(&ratio);
    println!("|Ft|/Fz at 150 mm/s: {r:.3} (configured {g:.3})");
    assert!((r - g).abs() < 0.05 * g, "|Ft|/Fz {r} vs configured {g}");
    assert!(out.iter().all(|o| o.wrench_true[0] < 0.0), "friction must oppose sliding along +x");
}

#[test]
fn stick_slip_shows_at_low_speed_only() {
    let stuck = |out: &[StepOutput], v: f64| {
        out.iter().filter(|o| o.contact.slip_speed_m_s < 0.2 * v).count() as f64 / out.len() as f64
    };
    let slow = slide(5.0, 200, 600);
    let fast = slide(150.0, 100, 350);
    let fx = |o: &[StepOutput]| o.iter().map(|s| s.wrench_true[0]).collect::<Vec<_>>();
    let (st_slow, st_fast) = (stuck(&slow, 0.005), stuck(&fast, 0.150));
    let (sd_slow, sd_fast) = (std(&fx(&slow)), std(&fx(&fast)));
    println!("stuck share 5 mm/s {st_slow:.2}, 150 mm/s {st_fast:.2}; sd(Fx) {sd_slow:.3} vs {sd_fast:.3} N");
    assert!(st_slow > 0.15, "the skin patch hardly sticks at 5 mm/s ({st_slow})");
    assert!(st_fast < 0.02, "the skin patch sticks at 150 mm/s ({st_fast})");
    assert!(sd_slow > 3.0 * sd_fast, "no stick-slip oscillation: sd(Fx) {sd_slow} vs {sd_fast}");
}

#[test]
fn slip_speed_changes_shear_much_more_than_normal_force() {
    // Fig. 1b: between 20 and 150 mm/s, at the same commanded depth.
    let a = slide(20.0, 100, 1000);
    let b = slide(150.0, 100, 350);
    let m = |o: &[StepOutput], k: usize| {
        mean(&o.iter().map(|s| s.wrench_true[k].abs()).collect::<Vec<_>>())
    };
    let dx = (m(&b, 0) - m(&a, 0)).abs() / m(&a, 0) * 100.0;
    let dz = (m(&b, 2) - m(&a, 2)).abs() / m(&a, 2) * 100.0;
    println!("20 -> 150 mm/s: |Fx| changes {dx:.1} %, Fz {dz:.1} %");
    assert!(dx > 10.0, "|Fx| changes only {dx} %");
    assert!(dx > 5.0 * dz, "|Fx| changes {dx} % and Fz {dz} %");
}

/// Runs the PID variable-admittance law on the true force over a track.
fn pid_va_on(mut c: SceneConfig, speed_mm_s: f64, printed: bool) -> Vec<StepOutput> {
    c.trajectory.speed_mm_s = speed_mm_s;
    let mut s = Scene::new(c).expect("scene");
    s.set_render_camera(false);
    let va =
        VariableAdmittanceConfig { printed_eq26: printed, ..VariableAdmittanceConfig::default() };
    let mut law = VariableAdmittance::new(va).expect("law");
    let mut o = s.reset(3, 2.0).expect("reset");
    let mut out = Vec::new();
    while !o.track_done && out.len() < 20_000 {
        let v = law.command(o.wrench_true[2], 2.0, 0.005);
        o = s.step(v).expect("step");
        out.push(o);
    }
    out
}

fn pid_va_run(speed_mm_s: f64, printed: bool, nuts: bool) -> Vec<StepOutput> {
    let mut c = SceneConfig::default();
    if !nuts {
        c.nuts.nuts.clear();
    }
    pid_va_on(c, speed_mm_s, printed)
}

#[test]
fn nut_crossing_at_150_mm_s_spikes_then_recovers() {
    // One nut early on the track, so there is room to recover after it.
    let mut c = SceneConfig::default();
    c.nuts.nuts.truncate(1);
    c.nuts.nuts[0].position_m[0] = -0.08;
    let out = pid_va_on(c, 150.0, false);
    let at_nut: Vec<f64> =
        out.iter().filter(|o| o.in_nut_region).map(|o| o.wrench_true[2]).collect();
    let peak = at_nut.iter().copied().fold(0.0, f64::max);
    let low = at_nut.iter().copied().fold(f64::MAX, f64::min);
    let left = out.iter().rposition(|o| o.in_nut_region).expect("the track crosses the nut");
    let settled = out
        .iter()
        .rposition(|o| (o.wrench_true[2] - 2.0).abs() >= 0.3)
        .map_or(left, |k| k.max(left));
    let recovery_s = out[settled].time_s - out[left].time_s;
    let tail: Vec<f64> = out[settled + 1..].iter().map(|o| o.wrench_true[2]).collect();
    println!("150 mm/s: peak {peak:.2} N, lowest {low:.2} N at the nut, back within 2 ± 0.3 N {recovery_s:.2} s after it, then {:.3} ± {:.3} N", mean(&tail), std(&tail));
    assert!(peak > 5.0, "peak at the nut only {peak} N");
    assert!(low < 1.0, "no force drop after the nut (lowest {low} N)");
    assert!(recovery_s < 1.0, "took {recovery_s} s to recover");
    assert!(tail.len() > 40, "recovered only at the very end of the track");
}

#[test]
fn nut_effect_grows_with_speed() {
    let peak = |v: f64| {
        pid_va_run(v, false, true)
            .iter()
            .filter(|o| o.in_nut_region)
            .map(|o| o.wrench_true[2])
            .fold(0.0, f64::max)
    };
    let peaks: Vec<f64> = [20.0, 50.0, 100.0, 150.0].iter().map(|&v| peak(v)).collect();
    println!("peaks at the nuts for 20/50/100/150 mm/s: {peaks:?}");
    assert!(peaks.windows(2).all(|w| w[1] > w[0]), "peaks do not grow with speed: {peaks:?}");
}

#[test]
fn consistent_eq26_holds_2_n_and_printed_form_drifts() {
    let tail = |out: &[StepOutput]| {
        mean(&out[out.len() / 2..].iter().map(|o| o.wrench_true[2]).collect::<Vec<_>>())
    };
    let consistent = tail(&pid_va_run(20.0, false, false));
    let printed = tail(&pid_va_run(20.0, true, false));
    println!("flat plate, 20 mm/s: consistent form {consistent:.3} N, printed form {printed:.3} N");
    assert!((consistent - 2.0).abs() < 0.05, "consistent Eq. 26 holds {consistent} N");
    // The printed +F_d/B term lifts the sensor at F_d/B until the integral cancels it (or
    // contact is lost): it cannot hold the desired force.
    assert!((printed - 2.0).abs() > 0.2, "printed Eq. 26 holds {printed} N");
}
