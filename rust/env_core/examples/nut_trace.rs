//! The force over the first nut under the paper's PID variable admittance on the true force,
//! one line per second control step while the dome crosses it: what makes the force spike and
//! drop there (servo latency, velocity and acceleration limits).
//!
//! `cargo run --release --example nut_trace [-- SPEED_MM_S]` (default 150 mm/s).

use env_core::controllers::{ForceController, VariableAdmittance, VariableAdmittanceConfig};
use env_core::{Scene, SceneConfig};

fn main() {
    let speed: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(150.0);
    let mut c = SceneConfig::default();
    c.trajectory.speed_mm_s = speed;
    let mut s = Scene::new(c).expect("scene");
    s.set_render_camera(false);
    let mut law = VariableAdmittance::new(VariableAdmittanceConfig::default()).expect("law");
    let mut o = s.reset(2, 2.0).expect("reset");
    let mut k = 0;
    while !o.track_done {
        let v = law.command(o.wrench_true[2], 2.0, 0.005);
        o = s.step(v).expect("step");
        if o.position_m[0] > -0.085 && o.position_m[0] < -0.02 && k % 2 == 0 {
            println!(
                "x {:7.2} mm z {:6.2} mm vz {:7.1} mm/s cmd {:7.1} Fx {:6.2} Fz {:6.2} nut {:.2} pts {}",
                o.position_m[0] * 1e3,
                o.position_m[2] * 1e3,
                o.normal_velocity_m_s * 1e3,
                v * 1e3,
                o.wrench_true[0],
                o.wrench_true[2],
                o.contact.nut_share,
                o.contact.points_in_contact
            );
        }
        k += 1;
    }
}
