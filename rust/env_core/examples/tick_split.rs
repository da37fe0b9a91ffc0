//! `Tactip::tick` alone, along the default track at a fixed height (no servo, no F/T, no camera),
//! for both sensor builds: ns per physics tick and a fingerprint of every wrench and pin bit, so
//! that a speed change can be checked to give the same numbers.
//! `cargo run --release --example tick_split [-- flat|nuts|both]`.
//!
//! One run of `TICKS` ticks reads the pins each frame (20 ticks) and fingerprints everything;
//! the timing then replays `SEGMENTS` stretches of it from clones of the dome, each `REPEATS`
//! times without pins, and keeps each stretch's fastest (the machine is shared: the minimum is
//! the run that other work did not interrupt).
use env_core::nuts::{build_nuts, Nut};
use env_core::plate::Plate;
use env_core::tactip::Tactip;
use env_core::trajectory::Trajectory;
use env_core::SceneConfig;

const TICKS: usize = 6000;
const SEGMENTS: usize = 12;
const SEGMENT_TICKS: usize = 100;
const REPEATS: usize = 40;
const SPEED_MM_S: f64 = 50.0;

/// FNV-1a over 64-bit words.
fn mix(h: &mut u64, v: u64) {
    *h = (*h ^ v).wrapping_mul(0x100_0000_01b3);
}

struct Bench {
    plate: Plate,
    nuts: Vec<Nut>,
    track: Trajectory,
    dt: f64,
    z: f64,
    t0: f64,
}

impl Bench {
    /// Ticks `k0 + 1 ..= k1` of the run; wrench bits into `h`, and the pins each frame if `pins`.
    fn ticks(
        &self,
        t: &mut Tactip,
        k0: usize,
        k1: usize,
        h: &mut u64,
        pins: Option<&mut Vec<[f64; 3]>>,
    ) {
        let mut pins = pins;
        let mut prev = self.track.point_at(self.t0 + k0 as f64 * self.dt);
        for k in k0 + 1..=k1 {
            let [x, y] = self.track.point_at(self.t0 + k as f64 * self.dt);
            let v = [(x - prev[0]) / self.dt, (y - prev[1]) / self.dt, 0.0];
            prev = [x, y];
            let c = t.tick([x, y, self.z], v, &self.plate, &self.nuts);
            c.wrench.iter().for_each(|w| mix(h, w.to_bits()));
            mix(h, u64::from(c.points_in_contact));
            if let Some(p) = pins.as_deref_mut() {
                if k % 20 == 0 {
                    t.pin_positions(p);
                    p.iter().flatten().for_each(|v| mix(h, v.to_bits()));
                }
            }
        }
    }
}

fn run(sensor: &str, nuts_on: bool) {
    let mut cfg = SceneConfig::default().with_sensor(sensor).expect("sensor");
    cfg.trajectory.speed_mm_s = SPEED_MM_S;
    if !nuts_on {
        cfg.nuts.nuts.clear();
    }
    let dt = cfg.rates.physics_dt();
    let track = Trajectory::new(&cfg.trajectory);
    let mut tactip = Tactip::new(&cfg.tactip, dt);
    let b = Bench {
        plate: Plate::shared(&cfg.plate, cfg.plate.surface_seed.unwrap_or(0)).expect("plate"),
        nuts: build_nuts(&cfg.nuts),
        // Start where the nuts are near (a third of the track), so both regimes are timed.
        t0: if nuts_on { 0.3 * track.duration_s() } else { 0.0 },
        track,
        dt,
        z: -tactip.static_flat_depth(2.0),
    };
    let [x, y] = b.track.point_at(b.t0);
    tactip.reset([x, y, b.z], &b.plate, &b.nuts, 0);
    let mut pins = vec![[0.0; 3]; tactip.num_pins()];
    let (mut hash, mut starts) = (0xcbf2_9ce4_8422_2325u64, Vec::new());
    let every = TICKS / SEGMENTS;
    for s in 0..SEGMENTS {
        starts.push(tactip.clone());
        b.ticks(&mut tactip, s * every, (s + 1) * every, &mut hash, Some(&mut pins));
    }
    let mut total_ns = 0.0;
    for (s, start) in starts.iter().enumerate() {
        let mut best = f64::INFINITY;
        for _ in 0..REPEATS {
            let mut t = start.clone();
            let mut h = 0;
            let clock = std::time::Instant::now();
            b.ticks(&mut t, s * every, s * every + SEGMENT_TICKS, &mut h, None);
            best = best.min(clock.elapsed().as_secs_f64());
            std::hint::black_box(h);
        }
        total_ns += best * 1e9;
    }
    let place = if nuts_on { "nuts" } else { "flat" };
    let ns = total_ns / (SEGMENTS * SEGMENT_TICKS) as f64;
    println!("{sensor} {place}: {ns:.0} ns/tick (fastest of {REPEATS}); fingerprint {hash:016x}");
}

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "both".into());
    for sensor in ["tactip-v1", "tactip-v2"] {
        if which != "nuts" {
            run(sensor, false);
        }
        if which != "flat" {
            run(sensor, true);
        }
    }
}
