//! The visible skin's memory: how what the camera sees of the TacTip's gel lags and remembers
//! the contact, so that one frame belongs to the load history, not only to the present force.
//!
//! Four parts, all on the visible side (the force, the F/T and the oracle never read them):
//! - indentation: a Prony series of first-order creep branches per contact point, the fastest
//!   with `tactip.skin_lag_s`, the rest from `tactip.skin_memory.branches`; each branch recovers
//!   `unload_slowdown` times slower than it loads, so loading and unloading frames differ at
//!   equal force (hysteresis);
//! - shear creep: an offset of the pins that grows with the patch's slip distance towards a
//!   share of the skin's elastic shear, and relaxes in time;
//! - pins that lag the skin: a damped second-order follower on each pin's displacement,
//!   advanced exactly from frame to frame with the skin's motion taken as linear in between;
//! - gel temperature drift: a bounded Ornstein–Uhlenbeck walk from the skin's own RNG stream of
//!   the episode seed, scaling the pins' displacement (visible stiffness). `drift()` exposes it
//!   for the camera (an optics factor, if it wants one).
//!
//! Untouched points only decay, so their branches decay lazily (`decay`, `depths_now`), as the
//! contact side does with its Maxwell stress.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::config::{TactipConfig, MAX_SKIN_BRANCHES};

/// Branches per point: the fast `skin_lag_s` term plus the configured slow ones.
const BRANCHES: usize = MAX_SKIN_BRANCHES + 1;
/// Visible states below this are flushed to exact zeros, m.
const TINY: f64 = 1.0e-9;
/// ChaCha stream of the skin's drift RNG: the episode seed's other streams (plate, F/T noise,
/// camera) come from stream 0 of the master RNG, so drawing here never moves them.
const DRIFT_STREAM: u64 = 0x5c1a_0de7;

/// The gel's drift state as of the last frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GelDrift {
    /// Gel temperature above nominal, K (bounded by `tactip.drift.temperature_bound_k`).
    pub temperature_offset_k: f64,
    /// Pins' displacement per unit load relative to nominal (1 = nominal unit, >1 softer).
    pub visible_gain: f64,
}

/// A damped second-order follower's exact one-interval transition (see `Follower::advance`).
#[derive(Debug, Clone, Copy)]
struct Follower {
    omega: f64,
    zeta: f64,
}

impl Follower {
    /// Advances (x, ẋ) of ẍ + 2ζω ẋ + ω² x = ω² u over `h` s, with the target u moving linearly
    /// from `u0` to `u1`: in the error e = x − u the ramp is a constant forcing −2ζω u̇, whose
    /// particular solution is −2ζ u̇ / ω; the rest decays by the exact under-damped transition.
    fn advance(&self, x: &mut f64, xd: &mut f64, u0: f64, u1: f64, h: f64, phi: &[f64; 4]) {
        let r = (u1 - u0) / h;
        let ep = -2.0 * self.zeta * r / self.omega;
        let (y, yd) = (*x - u0 - ep, *xd - r);
        let (y1, yd1) = (phi[0] * y + phi[1] * yd, phi[2] * y + phi[3] * yd);
        *x = u1 + ep + y1;
        *xd = yd1 + r;
    }

    /// The transition matrix [[Φ11, Φ12], [Φ21, Φ22]] of the homogeneous system over `h` s.
    fn transition(&self, h: f64) -> [f64; 4] {
        let (w, z) = (self.omega, self.zeta);
        let sigma = z * w;
        let wd = w * (1.0 - z * z).sqrt();
        let (s, c, e) = ((wd * h).sin(), (wd * h).cos(), (-sigma * h).exp());
        [e * (c + sigma / wd * s), e * s / wd, -w * w * e * s / wd, e * (c - sigma / wd * s)]
    }
}

/// The visible skin's state and its dynamics (per contact point, per pin, and global).
#[derive(Debug, Clone)]
pub struct VisibleSkin {
    /// Share of the visible indentation held by each branch (they sum to 1).
    share: [f64; BRANCHES],
    /// Per tick blend towards the contact depth when loading and when recovering.
    load_blend: [f64; BRANCHES],
    unload_blend: [f64; BRANCHES],
    /// Branches in use: the fast one plus the configured slow ones (the rest stay zero and are
    /// never visited; their share is zero, so the visible depth is the same without them).
    used: usize,
    /// Per branch, every point's state, m (struct of arrays, so a tick's update of a run of
    /// points is one loop the compiler vectorises).
    branch: [Vec<f64>; BRANCHES],
    /// Scratch: each point's visible depth as of now (the lazily decayed branches combined).
    now: Vec<f64>,
    // Shear: the lagged elastic shear and the creep on top, world xy, m.
    shear_blend: f64,
    visible_shear_m: [f64; 2],
    creep_m: [f64; 2],
    creep_share: f64,
    inv_creep_length: f64,
    creep_keep: f64,
    // Pins: the follower, each pin's target and state of the last frame (displacements, m).
    follower: Option<Follower>,
    pin_target: Vec<[f64; 3]>,
    pin_x: Vec<[f64; 3]>,
    pin_v: Vec<[f64; 3]>,
    /// Tick of the last frame; `None` until the first frame after a reset.
    frame_tick: Option<u64>,
    // Drift.
    drift_cfg: crate::config::GelDriftConfig,
    rng: ChaCha8Rng,
    drift: GelDrift,
    drift_tick: u64,
    dt: f64,
}

impl VisibleSkin {
    pub fn new(cfg: &TactipConfig, points: usize, pins: usize, dt: f64) -> Self {
        let mem = &cfg.skin_memory;
        let blend = |tau: f64| if tau > 0.0 { 1.0 - (-dt / tau).exp() } else { 1.0 };
        let (mut share, mut load_blend, mut unload_blend) =
            ([0.0; BRANCHES], [0.0; BRANCHES], [0.0; BRANCHES]);
        share[0] = 1.0 - mem.branches.iter().map(|b| b.share).sum::<f64>();
        load_blend[0] = blend(cfg.skin_lag_s);
        unload_blend[0] = blend(cfg.skin_lag_s * mem.unload_slowdown);
        for (k, b) in mem.branches.iter().enumerate() {
            share[k + 1] = b.share;
            load_blend[k + 1] = blend(b.time_s);
            unload_blend[k + 1] = blend(b.time_s * mem.unload_slowdown);
        }
        let follower = (mem.pin_natural_hz > 0.0).then_some(Follower {
            omega: 2.0 * std::f64::consts::PI * mem.pin_natural_hz,
            zeta: mem.pin_damping_ratio,
        });
        Self {
            share,
            load_blend,
            unload_blend,
            used: 1 + mem.branches.len(),
            branch: std::array::from_fn(|_| vec![0.0; points]),
            now: vec![0.0; points],
            shear_blend: blend(cfg.skin_lag_s),
            visible_shear_m: [0.0; 2],
            creep_m: [0.0; 2],
            creep_share: mem.shear_creep_share,
            inv_creep_length: 1.0 / mem.shear_creep_length_m,
            creep_keep: (-dt / mem.shear_creep_relax_s).exp(),
            follower,
            pin_target: vec![[0.0; 3]; pins],
            pin_x: vec![[0.0; 3]; pins],
            pin_v: vec![[0.0; 3]; pins],
            frame_tick: None,
            drift_cfg: cfg.drift.clone(),
            rng: ChaCha8Rng::seed_from_u64(0),
            drift: GelDrift { temperature_offset_k: 0.0, visible_gain: 1.0 },
            drift_tick: 0,
            dt,
        }
    }

    /// Starts an episode at tick `now` with episode seed `seed`: no shear or creep, pins settled
    /// on their first frame, the gel at a temperature drawn from the walk's stationary law.
    pub fn reset(&mut self, seed: u64, now: u64) {
        self.visible_shear_m = [0.0; 2];
        self.creep_m = [0.0; 2];
        self.frame_tick = None;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.rng.set_stream(DRIFT_STREAM);
        let d = &self.drift_cfg;
        let t = if d.temperature_std_k > 0.0 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            (d.temperature_std_k * n).clamp(-d.temperature_bound_k, d.temperature_bound_k)
        } else {
            0.0
        };
        self.set_temperature(t);
        self.drift_tick = now;
    }

    /// Point `i` starts relaxed at contact depth `depth` (every branch settled there).
    pub fn settle_point(&mut self, i: usize, depth: f64) {
        for x in &mut self.branch[..self.used] {
            x[i] = depth.max(0.0);
        }
    }

    /// One tick of point `i` in contact at depth `depth` (≤ 0: none): each branch moves towards
    /// it, faster when it is loading than when it recovers.
    #[inline(always)]
    pub fn follow(&mut self, i: usize, depth: f64) {
        let rates = self.load_blend.iter().zip(&self.unload_blend);
        for (x, (&load, &unload)) in self.branch[..self.used].iter_mut().zip(rates) {
            x[i] = follow_one(x[i], depth, load, unload);
        }
    }

    /// `follow` for the points `start..start + depth.len()` at once, each at its `depth`, where
    /// `active` says so; the others are left as they are (they recover lazily, see `decay`).
    #[inline]
    pub fn follow_run(&mut self, start: usize, depth: &[f64], active: &[bool]) {
        let rates = self.load_blend.iter().zip(&self.unload_blend);
        for (x, (&load, &unload)) in self.branch[..self.used].iter_mut().zip(rates) {
            let x = &mut x[start..start + depth.len()];
            for ((x, &d), &a) in x.iter_mut().zip(depth).zip(active) {
                let v = follow_one(*x, d, load, unload);
                *x = if a { v } else { *x };
            }
        }
    }

    /// `ticks` skipped ticks of recovery of an untouched point `i` (one power per branch).
    #[inline]
    pub fn decay(&mut self, i: usize, ticks: i32) {
        for (x, &b) in self.branch[..self.used].iter_mut().zip(&self.unload_blend) {
            if x[i] != 0.0 {
                let v = x[i] * (1.0 - b).powi(ticks);
                x[i] = if v > TINY { v } else { 0.0 };
            }
        }
    }

    /// One tick of the pins' shear: the lagged elastic shear `shear_m` of the skin patch, and
    /// creep that builds up with the patch's slip (speed `slip_speed_m_s`) and relaxes.
    pub fn follow_shear(&mut self, shear_m: [f64; 2], slip_speed_m_s: f64) {
        let grow = (slip_speed_m_s * self.dt * self.inv_creep_length).min(1.0);
        let states = self.visible_shear_m.iter_mut().zip(self.creep_m.iter_mut());
        for (&s, (lagged, creep)) in shear_m.iter().zip(states) {
            *lagged += self.shear_blend * (s - *lagged);
            *creep = (*creep + grow * (self.creep_share * s - *creep)) * self.creep_keep;
        }
    }

    /// The pins' shear drift as the camera sees it (lagged elastic shear plus creep), m.
    pub fn visible_shear_m(&self) -> [f64; 2] {
        [self.visible_shear_m[0] + self.creep_m[0], self.visible_shear_m[1] + self.creep_m[1]]
    }

    /// Each point's visible depth at tick `now`, with `stamp[i]` the tick point `i` was last
    /// brought up to date: its skipped recovery is applied to a copy, never to the state, so
    /// reading the skin never changes it.
    pub fn depths_now(&mut self, now: u64, stamp: &[u64]) -> &[f64] {
        for (i, out) in self.now.iter_mut().enumerate() {
            let skipped = now - stamp[i];
            let n = skipped.min(i32::MAX as u64) as i32;
            let mut v = 0.0;
            for (x, (&share, &b)) in
                self.branch[..self.used].iter().zip(self.share.iter().zip(&self.unload_blend))
            {
                let x = x[i];
                if x != 0.0 {
                    let keep = if skipped > 0 { (1.0 - b).powi(n) } else { 1.0 };
                    v += share * x * keep;
                }
            }
            *out = v;
        }
        &self.now
    }

    /// Turns the skin's pin displacements `disp` (targets, m, sensor frame) at tick `now` into
    /// what the camera sees: scaled by the drifting gel stiffness, then followed by the pins'
    /// second-order lag. A second call at the same tick changes nothing.
    pub fn settle_pins(&mut self, now: u64, disp: &mut [[f64; 3]]) {
        self.advance_drift(now);
        let g = self.drift.visible_gain;
        disp.iter_mut().flatten().for_each(|v| *v *= g);
        let Some(f) = self.follower else {
            return;
        };
        match self.frame_tick {
            Some(t) if t < now => {
                let h = (now - t) as f64 * self.dt;
                let phi = f.transition(h);
                let states = self.pin_x.iter_mut().zip(self.pin_v.iter_mut());
                for ((u0, u1), (x, v)) in self.pin_target.iter_mut().zip(disp.iter()).zip(states) {
                    for k in 0..3 {
                        f.advance(&mut x[k], &mut v[k], u0[k], u1[k], h, &phi);
                    }
                    *u0 = *u1;
                }
            }
            Some(_) => {}
            None => {
                self.pin_target.copy_from_slice(disp);
                self.pin_x.copy_from_slice(disp);
                self.pin_v.iter_mut().for_each(|v| *v = [0.0; 3]);
            }
        }
        self.frame_tick = Some(now);
        disp.copy_from_slice(&self.pin_x);
    }

    /// The gel's drift as of the last frame (for the camera: an optics factor if it wants one).
    pub fn drift(&self) -> GelDrift {
        self.drift
    }

    /// Exact Ornstein–Uhlenbeck step from the last drift tick to `now`, clamped to the bound.
    fn advance_drift(&mut self, now: u64) {
        let d = &self.drift_cfg;
        if now <= self.drift_tick || d.temperature_std_k == 0.0 {
            return;
        }
        let h = (now - self.drift_tick) as f64 * self.dt;
        let a = (-h / d.temperature_time_s).exp();
        let n: f64 = StandardNormal.sample(&mut self.rng);
        let t =
            a * self.drift.temperature_offset_k + d.temperature_std_k * (1.0 - a * a).sqrt() * n;
        self.set_temperature(t.clamp(-d.temperature_bound_k, d.temperature_bound_k));
        self.drift_tick = now;
    }

    fn set_temperature(&mut self, t: f64) {
        self.drift =
            GelDrift { temperature_offset_k: t, visible_gain: 1.0 + self.drift_cfg.gain_per_k * t };
    }
}

/// One tick of one branch state `x` towards contact depth `depth` (≤ 0: none), blending by `load`
/// when it is loading and by `unload` when it recovers; flushed to zero below `TINY`.
#[inline(always)]
fn follow_one(x: f64, depth: f64, load: f64, unload: f64) -> f64 {
    let d = depth.max(0.0);
    let b = if d > x { load } else { unload };
    let v = x + b * (d - x);
    if v > TINY {
        v
    } else {
        0.0
    }
}
