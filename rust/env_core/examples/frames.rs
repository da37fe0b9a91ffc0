//! Writes raw frames (CHW u8) for a few states to /tmp/frames_*.bin for inspection.
use env_core::{Scene, SceneConfig};
fn main() {
    let mut cfg = SceneConfig::default();
    cfg.nuts.nuts.clear();
    cfg.trajectory.speed_mm_s = 1.0;
    cfg.trajectory.ramp_s = 2.0;
    for f in [0.5, 2.0, 4.0, 8.0] {
        let mut s = Scene::new(cfg.clone()).expect("scene");
        s.reset(9, f).expect("reset");
        for _ in 0..4 {
            s.step(0.0).expect("step");
        }
        std::fs::write(format!("/tmp/frames_{f}.bin"), s.image()).expect("write");
        let o = s.last();
        println!(
            "{f} N: Fz {:.2} apex z {:.2} mm, contact pts {}",
            o.wrench_true[2],
            o.position_m[2] * 1e3,
            o.contact.points_in_contact
        );
    }
}
