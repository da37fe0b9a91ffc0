//! A steady sliding loop for profiling the control step (no camera).
use env_core::{Scene, SceneConfig};
fn main() {
    let mut cfg = SceneConfig::default();
    cfg.trajectory.speed_mm_s = 20.0;
    cfg.nuts.nuts.clear();
    let mut s = Scene::new(cfg).expect("scene");
    s.set_render_camera(false);
    s.reset(0, 2.0).expect("reset");
    let t0 = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..20000 {
        acc += s.step(0.0).expect("step").wrench_true[2];
    }
    println!("{:.1} us/step ({acc:.1})", t0.elapsed().as_secs_f64() / 20000.0 * 1e6);
}
