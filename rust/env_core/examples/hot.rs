//! A steady sliding loop for profiling the control step (no camera).
//! `cargo run --release --example hot [-- nuts]`: with `nuts`, an episode on the default nut
//! track at 2 % speed under PID-VA on the F/T sensor (residual action 0: the Python bench's
//! scenario), else the bare scene on a flat plate at 20 mm/s with the height held.
use env_core::{ActionMode, Episode, ForceSource, Scene, SceneConfig, TaskConfig};

const STEPS: usize = 3000; // the 2 % nut track lasts 3,004 steps

fn best_of_5(mut run: impl FnMut() -> f64) -> (f64, f64) {
    let (mut best, mut acc) = (f64::INFINITY, 0.0);
    for _ in 0..5 {
        let t0 = std::time::Instant::now();
        acc += run();
        best = best.min(t0.elapsed().as_secs_f64() / STEPS as f64 * 1e6);
    }
    (best, acc)
}

fn main() {
    let (best, acc) = if std::env::args().any(|a| a == "nuts") {
        let mut e = Episode::new(
            SceneConfig::default(),
            TaskConfig::default(),
            ForceSource::Ft,
            ActionMode::Residual,
        )
        .expect("episode");
        e.set_render_camera(false);
        best_of_5(|| {
            e.reset(0).expect("reset");
            (0..STEPS).map(|_| e.step(0.0).expect("step").force_true[2]).sum()
        })
    } else {
        let mut cfg = SceneConfig::default();
        cfg.trajectory.speed_mm_s = 20.0;
        cfg.nuts.nuts.clear();
        let mut s = Scene::new(cfg).expect("scene");
        s.set_render_camera(false);
        best_of_5(|| {
            s.reset(0, 2.0).expect("reset");
            (0..STEPS).map(|_| s.step(0.0).expect("step").wrench_true[2]).sum()
        })
    };
    println!("{best:.1} us/step, best of 5 (mean force {:.4} N)", acc / (5 * STEPS) as f64);
}
