use env_core::{ActionMode, Episode, ForceSource, SceneConfig, TaskConfig};
fn main() {
    let mut cfg = SceneConfig::default();
    if std::env::var("NONUTS").is_ok() { cfg.nuts.nuts.clear(); }
    if let Ok(v) = std::env::var("SPEED") { cfg.trajectory.speed_mm_s = v.parse().unwrap(); }
    let mut e = Episode::new(cfg, TaskConfig::default(), ForceSource::Ft, ActionMode::Residual).unwrap();
    e.set_render_camera(false);
    let (mut tin, mut nin, mut tout, mut nout) = (0.0, 0, 0.0, 0);
    for _ in 0..3 {
        e.reset(0).unwrap();
        for _ in 0..3000 {
            let t0 = std::time::Instant::now();
            let t = e.step(0.0).unwrap();
            let dt = t0.elapsed().as_secs_f64();
            if t.scene.in_nut_region { tin += dt; nin += 1 } else { tout += dt; nout += 1 }
        }
    }
    println!("in nut {nin} steps {:.1} us, out {nout} steps {:.1} us", tin / nin as f64 * 1e6, tout / nout as f64 * 1e6);
}
