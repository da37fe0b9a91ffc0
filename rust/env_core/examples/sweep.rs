use env_core::{Scene, SceneConfig};
fn run(c: &SceneConfig, speed: f64) -> (f64, f64, f64, f64) {
    let mut c = c.clone();
    c.trajectory.speed_mm_s = speed;
    c.nuts.nuts.clear();
    let mut s = Scene::new(c).expect("scene");
    s.reset(1, 2.0).expect("reset");
    let (mut fx, mut fz, mut n, mut stuck, mut fxs) = (0.0, 0.0, 0, 0, Vec::new());
    for k in 0..600 {
        let o = s.step(0.0).expect("step");
        if k > 200 {
            fx += o.wrench_true[0];
            fz += o.wrench_true[2];
            fxs.push(o.wrench_true[0]);
            n += 1;
            if o.contact.slip_speed_m_s < 0.2 * speed / 1000.0 {
                stuck += 1;
            }
        }
    }
    let m = fx / n as f64;
    let sd = (fxs.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n as f64).sqrt();
    (m, fz / n as f64, sd, stuck as f64 / n as f64)
}
fn main() {
    let base = SceneConfig::default();
    for mass in [0.002, 0.01, 0.03] {
        for ks in [300.0, 800.0] {
            for cs in [0.3, 1.0, 3.0] {
                for s0 in [2500.0, 20000.0] {
                    let mut c = base.clone();
                    c.tactip.patch_mass_kg = mass;
                    c.tactip.shear_stiffness_n_m = ks;
                    c.tactip.shear_damping_n_s_m = cs;
                    c.tactip.friction.bristle_stiffness_per_m = s0;
                    c.tactip.friction.bristle_damping_s_per_m = 0.1;
                    let mut line = format!("m {mass} ks {ks} cs {cs} s0 {s0}:");
                    for v in [5.0, 20.0, 50.0, 150.0] {
                        let (fx, fz, sd, st) = run(&c, v);
                        line += &format!(" [{v}: fx {fx:.2} fz {fz:.2} sd {sd:.3} st {st:.2}]");
                    }
                    println!("{line}");
                }
            }
        }
    }
}
