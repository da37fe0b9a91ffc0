//! Quick look at the physics: static press, sliding at several speeds, a nut crossing.
use env_core::controllers::{ForceController, VariableAdmittance, VariableAdmittanceConfig};
use env_core::{Scene, SceneConfig};

fn main() {
    let cfg = SceneConfig::default();
    let scene = Scene::new(cfg.clone()).expect("scene");
    println!("points {}", scene.tactip().num_points());
    for d in [0.5e-3, 1e-3, 2e-3, 4e-3, 6e-3] {
        println!("static depth {:.1} mm -> {:.3} N", d * 1e3, scene.tactip().static_flat_force(d));
    }
    for speed in [5.0, 20.0, 50.0, 100.0, 150.0] {
        let mut c = cfg.clone();
        c.trajectory.speed_mm_s = speed;
        c.nuts.nuts.clear();
        let mut s = Scene::new(c).expect("scene");
        s.reset(1, 2.0).expect("reset");
        let (mut fx, mut fz, mut n, mut stuck, mut fxs) = (0.0, 0.0, 0, 0, Vec::new());
        let t0 = std::time::Instant::now();
        let steps = 400;
        for k in 0..steps {
            let o = s.step(0.0).expect("step");
            if k > 100 {
                fx += o.wrench_true[0];
                fz += o.wrench_true[2];
                fxs.push(o.wrench_true[0]);
                n += 1;
                if o.contact.slip_speed_m_s < 0.1 * speed / 1000.0 {
                    stuck += 1;
                }
            }
        }
        let el = t0.elapsed().as_secs_f64();
        let m = fx / n as f64;
        let sd = (fxs.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n as f64).sqrt();
        println!("speed {speed:5.0} mm/s: mean Fx {:.3} Fz {:.3} |Fx|/Fz {:.3} sd(Fx) {:.3} stuck {:.2}  {:.1} us/step", m, fz / n as f64, -m / (fz / n as f64), sd, stuck as f64 / n as f64, el / steps as f64 * 1e6);
    }
    for speed in [20.0, 150.0] {
        let mut c = cfg.clone();
        c.trajectory.speed_mm_s = speed;
        let mut s = Scene::new(c).expect("scene");
        let mut law = VariableAdmittance::new(VariableAdmittanceConfig::default()).expect("law");
        let mut o = s.reset(2, 2.0).expect("reset");
        let (mut peak, mut low) = (0.0f64, 10.0f64);
        let mut k = 0;
        let t0 = std::time::Instant::now();
        while !o.track_done {
            let v = law.command(o.wrench_true[2], 2.0, 0.005);
            o = s.step(v).expect("step");
            if o.in_nut_region {
                peak = peak.max(o.wrench_true[2]);
                low = low.min(o.wrench_true[2]);
            }
            if k % 40 == 0 {
                print!("{:.2}{} ", o.wrench_true[2], if o.in_nut_region { "*" } else { "" });
            }
            k += 1;
        }
        println!(
            "\nspeed {speed}: steps {k} peak {peak:.2} low {low:.2} final {:.2}  {:.1} us/step",
            o.wrench_true[2],
            t0.elapsed().as_secs_f64() / k as f64 * 1e6
        );
    }
}
