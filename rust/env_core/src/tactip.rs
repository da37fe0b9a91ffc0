//! The TacTip's soft contact: per-point penetration of the dome into the plate and the nuts, a
//! viscoelastic (standard linear solid) pressure law per point, a LuGre skin patch for friction
//! with stick-slip and a Stribeck drop, and the lagged skin deformation that moves the pins.
//!
//! Sensor frame: the dome's apex at the origin, its centre at (0, 0, R), z up. The dome never
//! rotates, so sensor-frame offsets add to the apex's world position directly.

use std::sync::Arc;

use crate::camera::pin_rest_positions;
use crate::config::TactipConfig;
use crate::memory::SharedCache;
use crate::nuts::Nut;
use crate::plate::{Located, Plate};
use crate::skin_memory::{GelDrift, VisibleSkin};

/// Substeps of the skin patch's tangential dynamics per physics tick (its bristles are stiff).
const PATCH_SUBSTEPS: usize = 20;
/// Height of the F/T mount above the dome's centre, m (torques are taken about it).
const MOUNT_ABOVE_CENTRE_M: f64 = 0.03;
/// Smoothing length of the skin's deformation field as the pins see it, m.
const SKIN_SMOOTHING_M: f64 = 2.5e-3;
/// Inner pins follow this share of the outer skin's local indentation.
const PIN_INDENT_GAIN: f64 = 0.75;
/// Lateral spread of the pins away from deeper indentation, per metre of local depth: the skin
/// flattens and the pins, normal to it, tilt outward (and hard at a nut's edge).
const PIN_SPREAD_GAIN: f64 = 0.5;
/// Depth-gradient scale below which the spread fades out (no direction at a contact's centre).
const SPREAD_FADE_SLOPE: f64 = 0.05;
/// Skin states below this are treated as zero, m or N.
const TINY: f64 = 1.0e-9;

/// One contact sample point on the dome's outer surface.
#[derive(Debug, Clone, Copy)]
struct DomePoint {
    offset: [f64; 3],
    /// Outward unit normal of the dome at the point.
    dir: [f64; 3],
    area_m2: f64,
    /// Half the spread of skin heights the point stands for: the pressure law is averaged over
    /// it, so rings of sample points engage smoothly instead of one by one.
    band_m: f64,
}

/// A pin's neighbourhood of contact points, with Gaussian weights (precomputed once).
#[derive(Debug, Clone)]
struct PinStencil {
    rest: [f64; 3],
    dir: [f64; 3],
    /// (point index, weight / total weight, (point dir − pin dir) · R)
    taps: Vec<(u32, f64, [f64; 3])>,
    /// The pin's share of the global shear drift: the skin is anchored at the rim.
    shear_share: f64,
}

/// What the contact did during the last physics tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactState {
    /// Wrench of the environment on the sensor at the F/T mount: force (N), torque (N·m).
    pub wrench: [f64; 6],
    /// Sum of contact pressures × areas, N.
    pub normal_load_n: f64,
    /// Dome points in contact.
    pub points_in_contact: u32,
    /// Share of the normal load carried by nuts, 0–1.
    pub nut_share: f64,
    /// Slip velocity of the skin patch over the surface, m/s.
    pub slip_speed_m_s: f64,
}

/// The soft dome with its per-point and patch state.
#[derive(Debug, Clone)]
pub struct Tactip {
    cfg: TactipConfig,
    points: Vec<DomePoint>,
    /// Largest `band_m` of any point: how far below a ring's height its points start to touch.
    max_band_m: f64,
    /// Index of each ring's first point, plus a final end index.
    ring_start: Vec<usize>,
    /// Height of each ring above the apex, m.
    ring_height: Vec<f64>,
    /// Horizontal radius of each ring about the apex, m.
    ring_radius: Vec<f64>,
    /// Elastic pressure law p = stiffness · √δ (1 + (δ/δ_s)²) (Pa), calibrated to the static press.
    stiffness: f64,
    relax_decay: f64,
    relax_gain: f64,
    // Per point state.
    elastic_prev: Vec<f64>,
    maxwell: Vec<f64>,
    /// What the camera sees of the skin: its memory of the load history (`skin_memory`).
    skin: VisibleSkin,
    /// Rings that hold points with elastic load, so they are visited on the tick contact ends.
    live_rings: usize,
    /// Ticks since construction, and per point the tick its state was last brought up to date.
    /// A point with no contact and no elastic load only decays (Maxwell stress by `relax_decay`,
    /// the visible skin's branches by their recovery rates), so that decay is applied lazily, in
    /// one power, when the point is next touched or the pins are read (`catch_up`).
    ticks: u64,
    stamp: Vec<u64>,
    /// Per point law coefficients with the stiffness folded in (see `shape_law`), struct of
    /// arrays so the per-tick law runs as one branch-free, vectorisable loop.
    law_lin: Vec<f64>,
    law_cubic: Vec<f64>,
    band: Vec<f64>,
    area: Vec<f64>,
    /// The runs of point indices visited this tick (whole rings, or the arcs of rings only a nut
    /// reaches), in increasing order: the passes below run over each as one dense loop.
    runs: Vec<(usize, usize)>,
    /// Per point scratch of this tick, valid over `runs`: whether the point is touched or still
    /// holds elastic load (`active`: untouched, relaxed skin is left alone), its signed depth
    /// (−1 m where nothing is near), the obstacle's normal, the projected-area factor
    /// max(−dir · n, 0) and the point's normal force.
    active: Vec<bool>,
    /// Indices of the nuts within reach of the dome this tick (most ticks: none), and the range
    /// of rings that can touch each.
    near_nuts: Vec<usize>,
    /// Each near nut's `Nut::ray_offsets` from this tick's dome centre (reused buffers).
    nut_offsets: Vec<Vec<f64>>,
    nut_rings: Vec<(usize, usize)>,
    depth: Vec<f64>,
    /// Where each point falls on the plate (`plate_contacts`' first pass).
    located: Vec<Located>,
    normal: Vec<[f64; 3]>,
    projected: Vec<f64>,
    force: Vec<f64>,
    /// This tick's bound on the plate's surface under the visited rings (`reach_rings`), m.
    plate_top: f64,
    // Skin patch (world xy): shear offset base − patch, patch velocity, LuGre bristle.
    shear_m: [f64; 2],
    patch_vel: [f64; 2],
    bristle_m: [f64; 2],
    /// Read-only and ~0.6 MB for 127 pins, so shared by every dome of the same geometry.
    pins: Arc<[PinStencil]>,
    last: ContactState,
    dt: f64,
}

impl Tactip {
    pub fn new(cfg: &TactipConfig, physics_dt: f64) -> Self {
        let (points, ring_start, ring_height) = sample_dome(cfg);
        let max_band_m = points.iter().map(|p| p.band_m).fold(0.0, f64::max);
        let mut t = Self {
            max_band_m,
            cfg: cfg.clone(),
            stiffness: 1.0,
            relax_decay: (-physics_dt / cfg.relax_time_s).exp(),
            relax_gain: 0.0,
            elastic_prev: vec![0.0; points.len()],
            maxwell: vec![0.0; points.len()],
            skin: VisibleSkin::new(cfg, points.len(), cfg.pins.count(), physics_dt),
            live_rings: 0,
            ticks: 0,
            stamp: vec![0; points.len()],
            law_lin: vec![0.0; points.len()],
            law_cubic: vec![0.0; points.len()],
            band: points.iter().map(|p| p.band_m).collect(),
            area: points.iter().map(|p| p.area_m2).collect(),
            runs: Vec::new(),
            active: vec![false; points.len()],
            near_nuts: Vec::new(),
            nut_offsets: Vec::new(),
            nut_rings: Vec::new(),
            depth: vec![0.0; points.len()],
            located: vec![Located::default(); points.len()],
            normal: vec![[0.0; 3]; points.len()],
            projected: vec![0.0; points.len()],
            force: vec![0.0; points.len()],
            plate_top: 0.0,
            shear_m: [0.0; 2],
            patch_vel: [0.0; 2],
            bristle_m: [0.0; 2],
            pins: Arc::new([]),
            last: ContactState::default(),
            dt: physics_dt,
            ring_radius: ring_height
                .iter()
                .map(|&h| (h * (2.0 * cfg.dome_radius_m - h)).max(0.0).sqrt())
                .collect(),
            points,
            ring_start,
            ring_height,
        };
        // Exact relaxation of the Maxwell branch for a linear ramp of the elastic law over a tick.
        let tau = cfg.relax_time_s;
        t.relax_gain = cfg.relax_share * (1.0 - t.relax_decay) * tau / physics_dt;
        t.stiffness = cfg.calib_force_n / t.relaxed_flat_force(cfg.calib_depth_m, 1.0);
        let s2 = cfg.stiffening_depth_m * cfg.stiffening_depth_m;
        for (i, p) in t.points.iter().enumerate() {
            t.law_lin[i] = t.stiffness * (2.0 / 3.0) / (2.0 * p.band_m);
            t.law_cubic[i] = t.stiffness * (2.0 / 7.0) / (s2 * 2.0 * p.band_m);
        }
        t.pins = STENCILS.get_or_build(stencil_key(cfg), || build_pin_stencils(cfg, &t.points));
        t
    }

    /// The elastic pressure law without its stiffness, √δ (1 + (δ / δ_s)²), averaged over the
    /// heights δ ± w that one sample point stands for (zero where δ < 0).
    #[inline]
    fn shape_law(&self, depth: f64, w: f64) -> f64 {
        let hi = depth + w;
        if hi <= 0.0 {
            return 0.0;
        }
        let lo = (depth - w).max(0.0);
        let p15 = |x: f64| x * x.sqrt();
        let p35 = |x: f64| x * x * x * x.sqrt();
        let s = self.cfg.stiffening_depth_m;
        ((2.0 / 3.0) * (p15(hi) - p15(lo)) + (2.0 / 7.0) * (p35(hi) - p35(lo)) / (s * s))
            / (2.0 * w)
    }

    /// Relaxed normal force of a press `depth` into a flat plane with stiffness `k`.
    fn relaxed_flat_force(&self, depth: f64, k: f64) -> f64 {
        let f: f64 = self
            .points
            .iter()
            .map(|p| self.shape_law(depth - p.offset[2], p.band_m) * p.area_m2 * (-p.dir[2]))
            .sum();
        (1.0 - self.cfg.relax_share) * k * f
    }

    /// The configured static law: relaxed normal force of a press to `depth` on a flat plane, N.
    pub fn static_flat_force(&self, depth_m: f64) -> f64 {
        self.relaxed_flat_force(depth_m, self.stiffness)
    }

    /// Indentation depth that gives `force_n` on a flat plane at rest (bisection on the law).
    pub fn static_flat_depth(&self, force_n: f64) -> f64 {
        let (mut lo, mut hi) = (0.0, self.cfg.dome_radius_m * 0.5);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.static_flat_force(mid) < force_n {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    pub fn num_points(&self) -> usize {
        self.points.len()
    }

    pub fn num_pins(&self) -> usize {
        self.pins.len()
    }

    pub fn last(&self) -> &ContactState {
        &self.last
    }

    /// Shear offset of the skin patch behind the sensor base, m (what the pins drift by).
    pub fn shear_m(&self) -> [f64; 2] {
        self.shear_m
    }

    /// Clears all skin state and starts relaxed at the geometry of `apex` (the elastic load of
    /// each point as it rests there, no Maxwell stress, no shear). `seed` is the episode's: the
    /// visible skin's drift draws from its own stream of it, never from the physics' RNGs.
    pub fn reset(&mut self, apex: [f64; 3], plate: &Plate, nuts: &[Nut], seed: u64) {
        self.maxwell.iter_mut().for_each(|v| *v = 0.0);
        self.shear_m = [0.0; 2];
        self.patch_vel = [0.0; 2];
        self.bristle_m = [0.0; 2];
        self.skin.reset(seed, self.ticks);
        self.live_rings = self.ring_height.len();
        let near: Vec<usize> = (0..nuts.len()).collect();
        for i in 0..self.points.len() {
            let d = self.penetration(i, apex, plate, nuts, &near).map_or(-1.0, |(d, _)| d);
            self.elastic_prev[i] = elastic_law(d, self.band[i], self.law_lin[i], self.law_cubic[i]);
            self.skin.settle_point(i, d);
        }
        self.stamp.iter_mut().for_each(|t| *t = self.ticks);
        self.update_live_rings();
        self.last = ContactState::default();
    }

    /// Depth and obstacle normal of dome point `i` with the apex at `apex`: vertical against the
    /// plate's heightfield, radial from the dome's centre against the nuts. The depth may be
    /// slightly negative (down to −band) for the plate, where the point's band starts to touch.
    #[inline(always)] // an out-of-line Option return stalls on store forwarding in `tick`
    fn penetration(
        &self,
        i: usize,
        apex: [f64; 3],
        plate: &Plate,
        nuts: &[Nut],
        near: &[usize],
    ) -> Option<(f64, [f64; 3])> {
        self.penetration_within(i, apex, plate, plate.max_height_m(), nuts, near, &[])
    }

    /// `penetration`, with
    /// `plate_top` a bound on the plate's surface under the point (`max_height_m` or tighter);
    /// `offsets`: the near nuts' `ray_offsets` from this apex's dome centre, or empty.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn penetration_within(
        &self,
        i: usize,
        apex: [f64; 3],
        plate: &Plate,
        plate_top: f64,
        nuts: &[Nut],
        near: &[usize],
        offsets: &[Vec<f64>],
    ) -> Option<(f64, [f64; 3])> {
        let pt = &self.points[i];
        let o = pt.offset;
        let p = [apex[0] + o[0], apex[1] + o[1], apex[2] + o[2]];
        let mut best: Option<(f64, [f64; 3])> = None;
        if p[2] < plate_top + pt.band_m {
            if let Some(s) = plate.surface_at(p[0], p[1]) {
                let depth = (s.height_m - p[2]) * s.normal[2];
                if depth > -pt.band_m {
                    best = Some((depth, s.normal));
                }
            }
        }
        if !near.is_empty() {
            let r = self.cfg.dome_radius_m;
            let c = [apex[0], apex[1], apex[2] + r];
            for (slot, nut) in near.iter().map(|&k| &nuts[k]).enumerate() {
                if !nut.segment_near(c, p) {
                    continue;
                }
                let pen = match offsets.get(slot) {
                    Some(o) => nut.radial_penetration_from(o, pt.dir, r),
                    None => nut.radial_penetration(c, pt.dir, r),
                };
                if let Some(pen) = pen {
                    if best.is_none_or(|(d, _)| pen.depth_m > d) {
                        best = Some((pen.depth_m, pen.normal));
                    }
                }
            }
        }
        best
    }

    /// The plate's contact with points `a..b` (a run) with the apex at `apex`, as `penetration`
    /// finds it: into `active` (touched), `depth` (−1 m untouched) and `normal` (+z untouched).
    /// In two passes with no branch but on the plate's bound, each short so that many points
    /// are in flight (one long body is one long chain of latencies per point): where each point
    /// falls on the plate, then the surface there. `active` holds, between them, which points
    /// can touch at all (on the plate, below its bound: the same for a ring's points).
    #[inline(always)] // into `tick_portable`'s AVX2 build (see `tick`)
    fn plate_contacts(&mut self, a: usize, b: usize, apex: [f64; 3], plate: &Plate) {
        let top = self.plate_top;
        let points = &self.points[a..b];
        let (touched, depth, normal) =
            (&mut self.active[a..b], &mut self.depth[a..b], &mut self.normal[a..b]);
        let located = &mut self.located[a..b];
        for ((pt, at), can_touch) in points.iter().zip(located.iter_mut()).zip(touched.iter_mut()) {
            let o = pt.offset;
            *can_touch = apex[2] + o[2] < top + pt.band_m;
            if *can_touch {
                let (on_plate, here) = plate.locate_clamped(apex[0] + o[0], apex[1] + o[1]);
                (*at, *can_touch) = (here, on_plate);
            }
        }
        for (k, pt) in points.iter().enumerate() {
            if !touched[k] {
                // Off the plate or above it: the same for a ring's points, so predictable.
                (depth[k], normal[k]) = (-1.0, [0.0, 0.0, 1.0]);
                continue;
            }
            let s = plate.sample(located[k]);
            let d = (s.height_m - (apex[2] + pt.offset[2])) * s.normal[2];
            let hit = touched[k] & (d > -pt.band_m);
            touched[k] = hit;
            depth[k] = pick(hit, d, -1.0);
            let n = s.normal;
            normal[k] = [pick(hit, n[0], 0.0), pick(hit, n[1], 0.0), pick(hit, n[2], 1.0)];
        }
    }

    /// The near nuts' contact with points `a..b`, on top of `plate_contacts`' (the deeper wins,
    /// as in `penetration`).
    #[inline(always)] // into `tick_portable`'s AVX2 build (see `tick`)
    fn nut_contacts(&mut self, a: usize, b: usize, apex: [f64; 3], nuts: &[Nut], near: &[usize]) {
        let offsets = &self.nut_offsets[..near.len()];
        let r = self.cfg.dome_radius_m;
        let c = [apex[0], apex[1], apex[2] + r];
        for i in a..b {
            let pt = &self.points[i];
            let o = pt.offset;
            let p = [apex[0] + o[0], apex[1] + o[1], apex[2] + o[2]];
            let mut best = self.active[i].then(|| (self.depth[i], self.normal[i]));
            for (nut, offsets) in near.iter().map(|&k| &nuts[k]).zip(offsets) {
                if !nut.segment_near(c, p) {
                    continue;
                }
                if let Some(pen) = nut.radial_penetration_from(offsets, pt.dir, r) {
                    if best.is_none_or(|(d, _)| pen.depth_m > d) {
                        best = Some((pen.depth_m, pen.normal));
                    }
                }
            }
            if let Some((d, n)) = best {
                (self.active[i], self.depth[i], self.normal[i]) = (true, d, n);
            }
        }
    }

    /// After the contact passes over `a..b`: a point is active if touched or still holding
    /// elastic load (untouched, relaxed skin only decays: lazily, see `stamp`), and an active
    /// point is first brought up to `prev_tick`; its projected-area factor for the law.
    #[inline(always)] // into `tick_portable`'s AVX2 build (see `tick`)
    fn activate(&mut self, a: usize, b: usize, prev_tick: u64) {
        for i in a..b {
            let active = self.active[i] || self.elastic_prev[i] != 0.0;
            if active && self.stamp[i] != prev_tick {
                self.catch_up(i, prev_tick);
            }
            self.stamp[i] = if active { self.ticks } else { self.stamp[i] };
            self.active[i] = active;
            let (dir, n) = (self.points[i].dir, self.normal[i]);
            self.projected[i] = (-(dir[0] * n[0] + dir[1] * n[1] + dir[2] * n[2])).max(0.0);
        }
    }

    /// Which rings can touch anything with the apex at `apex`: those the plate can reach, plus
    /// for each nut in reach the rings wide enough to get to its footprint and low enough to
    /// get under its top (`nut_rings`, ring ranges; their nuts go to `near_nuts`). Returns the
    /// end of the plate's rings; `plate_top` bounds the surface under every ring visited.
    #[inline(always)] // into `tick_portable`'s AVX2 build (see `tick`)
    fn reach_rings(&mut self, apex: [f64; 3], plate: &Plate, nuts: &[Nut]) -> usize {
        let band = self.max_band_m;
        self.near_nuts.clear();
        self.nut_rings.clear();
        for (k, nut) in nuts.iter().enumerate() {
            let d = nut.xy_distance(apex[0], apex[1]);
            let first = self.ring_radius.partition_point(|&r| r < d);
            let last = self.ring_height.partition_point(|&h| h < nut.top_m() - apex[2] + band);
            if first < last {
                let slot = self.near_nuts.len();
                if self.nut_offsets.len() == slot {
                    self.nut_offsets.push(Vec::new());
                }
                let centre = [apex[0], apex[1], apex[2] + self.cfg.dome_radius_m];
                nut.ray_offsets(centre, &mut self.nut_offsets[slot]);
                self.near_nuts.push(k);
                self.nut_rings.push((first, last));
            }
        }
        let reach = |top: f64| self.ring_height.partition_point(|&h| h < top - apex[2] + band);
        let plate_rings = reach(plate.max_height_m());
        // The plate's highest point is far from most of it: bound the surface under the rings
        // that will be visited instead (`Plate::max_height_near`), which both skips the rings it
        // cannot reach and lets `penetration_within` skip points above it before any lookup.
        let visited =
            self.nut_rings.iter().fold(plate_rings.max(self.live_rings), |m, &(_, b)| m.max(b));
        self.plate_top = match visited {
            0 => plate.max_height_m(),
            n => plate.max_height_near(apex[0], apex[1], self.ring_radius[n - 1]),
        };
        reach(self.plate_top).min(plate_rings)
    }

    /// The points of ring `r` (beyond the plate's reach and holding no load) whose ray from the
    /// dome's centre can cross the near nuts' footprint boxes (`Nut::segment_near`), as up to
    /// two index ranges in increasing order: an arc about the nut's side, widened by two points
    /// either way. The whole ring when more than one near nut reaches it.
    fn nut_arc(&self, r: usize, apex: [f64; 3], nuts: &[Nut]) -> [std::ops::Range<usize>; 2] {
        let (start, end) = (self.ring_start[r], self.ring_start[r + 1]);
        let full = [start..end, end..end];
        let mut reaching =
            self.nut_rings.iter().zip(&self.near_nuts).filter(|((a, b), _)| (*a..*b).contains(&r));
        let (Some((_, &k)), None) = (reaching.next(), reaching.next()) else {
            return full;
        };
        let (n, rho) = (end - start, self.ring_radius[r]);
        if n < 8 || rho <= 0.0 {
            return full;
        }
        // Where the apex lies beyond an edge of the box (gap > 0), a point at angle φ on the ring
        // must lie past that edge: axis · (cos φ, sin φ) ≥ gap / ρ. The tightest bounds the arc.
        let (lo, hi) = nuts[k].xy_box();
        let (mut best_gap, mut axis) = (f64::NEG_INFINITY, 0.0);
        for (gap, angle) in [
            (lo[0] - apex[0], 0.0),
            (apex[0] - hi[0], std::f64::consts::PI),
            (lo[1] - apex[1], std::f64::consts::FRAC_PI_2),
            (apex[1] - hi[1], -std::f64::consts::FRAC_PI_2),
        ] {
            if gap > best_gap {
                (best_gap, axis) = (gap, angle);
            }
        }
        // With the apex over the box along both axes, no side bounds the arc.
        if best_gap <= 0.0 {
            return full;
        }
        let c = best_gap / rho;
        if c > 1.0 {
            return [end..end, end..end];
        }
        let half = c.acos();
        let per_point = std::f64::consts::TAU / n as f64;
        let phase = if r.is_multiple_of(2) { 0.0 } else { 0.5 * per_point };
        let first = ((axis - half - phase) / per_point).floor() as i64 - 2;
        let last = ((axis + half - phase) / per_point).ceil() as i64 + 2;
        if last - first + 1 >= n as i64 {
            return full;
        }
        let (a, b) = (first.rem_euclid(n as i64) as usize, last.rem_euclid(n as i64) as usize);
        if a <= b {
            [start + a..start + b + 1, end..end]
        } else {
            [start..start + b + 1, start + a..end]
        }
    }

    /// The runs of points to visit this tick (`runs`): the rings in reach, whole where the plate
    /// or a held load can reach them, else over the arc that can see the nut (`nut_arc`),
    /// adjacent ranges merged, in increasing index order (so the sums keep their order).
    #[inline(always)] // into `tick_portable`'s AVX2 build (see `tick`)
    fn collect_runs(&mut self, rings: usize, plate_rings: usize, apex: [f64; 3], nuts: &[Nut]) {
        let mut runs = std::mem::take(&mut self.runs);
        runs.clear();
        for r in 0..rings {
            if !self.ring_in_reach(r, plate_rings) {
                continue;
            }
            let (start, end) = (self.ring_start[r], self.ring_start[r + 1]);
            let [low, high] = if r < plate_rings.max(self.live_rings) {
                [start..end, end..end]
            } else {
                self.nut_arc(r, apex, nuts)
            };
            for range in [low, high].into_iter().filter(|r| !r.is_empty()) {
                match runs.last_mut() {
                    Some(last) if last.1 == range.start => last.1 = range.end,
                    _ => runs.push((range.start, range.end)),
                }
            }
        }
        self.runs = runs;
    }

    /// Whether ring `r` must be visited this tick (see `reach_rings`).
    #[inline]
    fn ring_in_reach(&self, r: usize, plate_rings: usize) -> bool {
        r < plate_rings.max(self.live_rings)
            || self.nut_rings.iter().any(|&(a, b)| (a..b).contains(&r))
    }

    fn update_live_rings(&mut self) {
        let last = self.elastic_prev.iter().rposition(|&e| e > 0.0);
        self.live_rings = last.map_or(0, |i| {
            self.ring_start.partition_point(|&st| st <= i).min(self.ring_height.len())
        });
    }

    /// Applies the decay that point `i` skipped while it was untouched (see `stamp`), flushing
    /// states that fell below `TINY` to exact zeros.
    #[inline]
    fn catch_up(&mut self, i: usize, now: u64) {
        let skipped = now - self.stamp[i];
        if skipped > 0 {
            let n = skipped.min(i32::MAX as u64) as i32;
            if self.maxwell[i] != 0.0 {
                let q = self.maxwell[i] * self.relax_decay.powi(n);
                self.maxwell[i] = if q.abs() > TINY { q } else { 0.0 };
            }
            self.skin.decay(i, n);
        }
        self.stamp[i] = now;
    }

    /// Advances the contact by one physics tick with the apex at `apex` moving at `base_vel`.
    ///
    /// Three passes: the geometric queries over the rings that can touch, which also collect the
    /// active points (touched, or still relaxing); the viscoelastic law over those; the sums in
    /// point order.
    ///
    /// On an x86-64 CPU with AVX2 and FMA the same code runs compiled for them (found at run
    /// time; the passes are inlined into it). It gives the same bits: Rust never fuses a
    /// multiply and an add on its own, and the library calls are the same
    /// (`cargo run --release -p env_core --example tick_split` prints a fingerprint of every
    /// wrench and pin bit, the same for both builds).
    pub fn tick(
        &mut self,
        apex: [f64; 3],
        base_vel: [f64; 3],
        plate: &Plate,
        nuts: &[Nut],
    ) -> ContactState {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has the features `tick_avx2` is compiled for (checked above).
            #[allow(unsafe_code)]
            return unsafe { self.tick_avx2(apex, base_vel, plate, nuts) };
        }
        self.tick_portable(apex, base_vel, plate, nuts)
    }

    /// `tick_portable` compiled for AVX2 and FMA.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn tick_avx2(
        &mut self,
        apex: [f64; 3],
        base_vel: [f64; 3],
        plate: &Plate,
        nuts: &[Nut],
    ) -> ContactState {
        self.tick_portable(apex, base_vel, plate, nuts)
    }

    /// `tick` in the baseline x86-64 build, whatever the CPU: what a CPU without AVX2 runs, so
    /// that a test can check both builds give the same bits.
    #[inline(always)]
    pub fn tick_portable(
        &mut self,
        apex: [f64; 3],
        base_vel: [f64; 3],
        plate: &Plate,
        nuts: &[Nut],
    ) -> ContactState {
        let plate_rings = self.reach_rings(apex, plate, nuts);
        self.ticks += 1;
        // State is current up to the previous tick; `tick_law` then advances it to this one.
        let prev_tick = self.ticks - 1;
        let rings =
            self.nut_rings.iter().fold(plate_rings.max(self.live_rings), |m, &(_, b)| m.max(b));
        self.collect_runs(rings, plate_rings, apex, nuts);
        let runs = std::mem::take(&mut self.runs);
        let near = std::mem::take(&mut self.near_nuts);
        for &(a, b) in &runs {
            self.plate_contacts(a, b, apex, plate);
            if !near.is_empty() {
                self.nut_contacts(a, b, apex, nuts, &near);
            }
            self.activate(a, b, prev_tick);
        }
        self.near_nuts = near;
        for &(a, b) in &runs {
            self.tick_law(a, b);
        }

        let (mut force, mut moment) = ([0.0f64; 3], [0.0f64; 3]);
        let (mut load, mut nut_load, mut count) = (0.0, 0.0, 0u32);
        let (mut cx, mut cy, mut cz) = (0.0, 0.0, 0.0);
        let mount_z = self.cfg.dome_radius_m + MOUNT_ABOVE_CENTRE_M;
        let top = plate.max_height_m();
        let mut live = 0;
        for i in runs.iter().flat_map(|&(a, b)| a..b) {
            let f = self.force[i];
            if f > 0.0 {
                // Pressure acts along the obstacle's normal on the skin area projected onto it.
                let n = self.normal[i];
                let fv = [f * n[0], f * n[1], f * n[2]];
                let o = self.points[i].offset;
                let r = [o[0], o[1], o[2] - mount_z];
                force = [force[0] + fv[0], force[1] + fv[1], force[2] + fv[2]];
                moment[0] += r[1] * fv[2] - r[2] * fv[1];
                moment[1] += r[2] * fv[0] - r[0] * fv[2];
                moment[2] += r[0] * fv[1] - r[1] * fv[0];
                load += f;
                if n[2] < 0.9 || o[2] + apex[2] > top {
                    nut_load += f;
                }
                cx += f * o[0];
                cy += f * o[1];
                cz += f * o[2];
                count += 1;
            }
            if self.elastic_prev[i] > 0.0 {
                live = i;
            }
        }
        self.runs = runs;
        self.live_rings =
            self.ring_start.partition_point(|&st| st <= live).min(self.ring_height.len());

        let friction = self.tick_patch(load, [base_vel[0], base_vel[1]]);
        // The skin pulls the base back with the patch's shear force, applied at the load centroid.
        let (fx, fy) = (-friction[0], -friction[1]);
        if load > 0.0 {
            let r = [cx / load, cy / load, cz / load - mount_z];
            moment[0] += -r[2] * fy;
            moment[1] += r[2] * fx;
            moment[2] += r[0] * fy - r[1] * fx;
        }
        force[0] += fx;
        force[1] += fy;
        self.last = ContactState {
            wrench: [force[0], force[1], force[2], moment[0], moment[1], moment[2]],
            normal_load_n: load,
            points_in_contact: count,
            nut_share: if load > 0.0 { nut_load / load } else { 0.0 },
            slip_speed_m_s: (self.patch_vel[0].powi(2) + self.patch_vel[1].powi(2)).sqrt(),
        };
        self.last
    }

    /// The per point law over the points `a..b` of a run, where they are active: elastic
    /// pressure (`shape_law` with the stiffness folded in), its Maxwell relaxation, the normal
    /// force and the visible skin's memory. One dense loop without branches, so it vectorises;
    /// an inactive point has depth −1, so its elastic load is 0 as is its `elastic_prev`, and
    /// only its Maxwell stress and visible skin need to be kept as they are.
    #[inline(always)] // into `tick_portable`'s AVX2 build (see `tick`)
    fn tick_law(&mut self, a: usize, b: usize) {
        let (decay, gain, s) = (self.relax_decay, self.relax_gain, self.cfg.relax_share);
        let depth = &self.depth[a..b];
        let active = &self.active[a..b];
        let (band, lin, cubic) = (&self.band[a..b], &self.law_lin[a..b], &self.law_cubic[a..b]);
        let (area, projected) = (&self.area[a..b], &self.projected[a..b]);
        let maxwell = &mut self.maxwell[a..b];
        let elastic_prev = &mut self.elastic_prev[a..b];
        let force = &mut self.force[a..b];
        // Two passes, each short, so that more points are in flight (see `plate_contacts`): the
        // elastic law (its square roots) into `force`, then the rest.
        for k in 0..depth.len() {
            force[k] = elastic_law(depth[k], band[k], lin[k], cubic[k]);
        }
        for k in 0..depth.len() {
            let elastic = force[k];
            let q = maxwell[k] * decay + gain * (elastic - elastic_prev[k]);
            // Flush decayed states to exact zeros so untouched skin stays exactly untouched.
            let flushed = pick(q.abs() > TINY, q, 0.0);
            maxwell[k] = pick(active[k], flushed, maxwell[k]);
            elastic_prev[k] = elastic;
            let pressure = ((1.0 - s) * elastic + q).max(0.0);
            force[k] = pick(elastic > 0.0, pressure * area[k] * projected[k], 0.0);
        }
        self.skin.follow_run(a, depth, active);
    }

    /// The skin patch between the rigid base and the surface, integrated in substeps:
    /// m v̇ = F_skin − F_friction, F_skin = k_s u + c_s u̇, LuGre friction with normal load N.
    /// Returns the skin's shear force on the patch (= minus its force on the base), N.
    #[inline(always)] // into `tick_portable`'s AVX2 build (see `tick`)
    fn tick_patch(&mut self, load: f64, base_vel: [f64; 2]) -> [f64; 2] {
        let fr = &self.cfg.friction;
        let ks = self.cfg.shear_stiffness_n_m * (load / self.cfg.calib_force_n).cbrt().max(0.25);
        let cs = self.cfg.shear_damping_n_s_m;
        let m = self.cfg.patch_mass_kg;
        let h = self.dt / PATCH_SUBSTEPS as f64;
        // Reciprocals hoisted: the substeps form one dependent chain, so divide latency adds up.
        let (inv_h, h_over_m, inv_stribeck) = (1.0 / h, h / m, 1.0 / fr.stribeck_speed_m_s);
        let sigma0 = fr.bristle_stiffness_per_m;
        let mut skin = [0.0; 2];
        for _ in 0..PATCH_SUBSTEPS {
            let v = self.patch_vel;
            let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
            let g = fr.mu_kinetic + (fr.mu_static - fr.mu_kinetic) * (-speed * inv_stribeck).exp();
            // Implicit in z: unconditionally stable for stiff bristles.
            let implicit = g / (g + sigma0 * speed * h);
            let mut friction = [0.0; 2];
            for k in 0..2 {
                let z_new = (self.bristle_m[k] + v[k] * h) * implicit;
                let z_dot = (z_new - self.bristle_m[k]) * inv_h;
                self.bristle_m[k] = z_new;
                friction[k] = load
                    * (sigma0 * z_new
                        + fr.bristle_damping_s_per_m * z_dot
                        + fr.viscous_s_per_m * v[k]);
                let rel = base_vel[k] - v[k];
                skin[k] = ks * self.shear_m[k] + cs * rel;
                self.patch_vel[k] = v[k] + h_over_m * (skin[k] - friction[k]);
                self.shear_m[k] += h * (base_vel[k] - self.patch_vel[k]);
            }
        }
        let slip =
            (self.patch_vel[0] * self.patch_vel[0] + self.patch_vel[1] * self.patch_vel[1]).sqrt();
        self.skin.follow_shear(self.shear_m, slip);
        skin
    }

    /// Pin positions in the sensor frame, displaced by the visible skin (`skin_memory`): pushed
    /// inward where the skin is indented, spread away from deep indentation, drifted by shear,
    /// then scaled by the gel's drift and lagged by the pins' own dynamics. Advances only
    /// visible state (the pins' follower and the drift), never the contact's, so rendering never
    /// changes the physics. `out.len()` must equal `num_pins()`.
    pub fn pin_positions(&mut self, out: &mut [[f64; 3]]) {
        let shear = self.skin.visible_shear_m();
        let visible = self.skin.depths_now(self.ticks, &self.stamp);
        for (pin, o) in self.pins.iter().zip(out.iter_mut()) {
            let (mut depth, mut grad) = (0.0, [0.0f64; 3]);
            for &(i, w, d) in &pin.taps {
                let v = visible[i as usize];
                if v > 0.0 {
                    depth += w * v;
                    grad = [grad[0] + w * v * d[0], grad[1] + w * v * d[1], grad[2] + w * v * d[2]];
                }
            }
            let inward = PIN_INDENT_GAIN * depth;
            // `grad` ≈ ℓ² ∇depth points towards deeper skin; the pin moves the other way.
            let norm = (grad[0] * grad[0] + grad[1] * grad[1] + grad[2] * grad[2]).sqrt();
            let spread = PIN_SPREAD_GAIN * depth
                / (norm + SPREAD_FADE_SLOPE * SKIN_SMOOTHING_M * SKIN_SMOOTHING_M);
            let sh = pin.shear_share;
            *o = [
                -inward * pin.dir[0] - spread * grad[0] - sh * shear[0],
                -inward * pin.dir[1] - spread * grad[1] - sh * shear[1],
                -inward * pin.dir[2] - spread * grad[2],
            ];
        }
        self.skin.settle_pins(self.ticks, out);
        for (pin, o) in self.pins.iter().zip(out.iter_mut()) {
            *o = [pin.rest[0] + o[0], pin.rest[1] + o[1], pin.rest[2] + o[2]];
        }
    }

    /// The gel's temperature drift as of the last frame (an optics factor for the camera).
    pub fn gel_drift(&self) -> GelDrift {
        self.skin.drift()
    }
}

/// `shape_law` times the stiffness, with its per point constants precomputed:
/// `lin` = k (2/3) / 2w, `cubic` = k (2/7) / (δ_s² 2w). Branch-free, so loops over it vectorise.
#[inline(always)]
fn elastic_law(depth: f64, band: f64, lin: f64, cubic: f64) -> f64 {
    let hi = (depth + band).max(0.0);
    let lo = (depth - band).max(0.0);
    let (a, b) = (hi * hi.sqrt(), lo * lo.sqrt());
    lin * (a - b) + cubic * (a * hi * hi - b * lo * lo)
}

/// `if c { a } else { b }` as bit masks, so that it compiles to no branch (a select the compiler
/// may turn into one, which mispredicts at every edge of the contact).
#[inline(always)]
fn pick(c: bool, a: f64, b: f64) -> f64 {
    let m = u64::from(c).wrapping_neg();
    f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

/// Rings of points over the dome, from the apex up to the configured polar angle.
fn sample_dome(cfg: &TactipConfig) -> (Vec<DomePoint>, Vec<usize>, Vec<f64>) {
    let r = cfg.dome_radius_m;
    let dtheta = cfg.contact_spacing_m / r;
    let rings = (cfg.contact_max_polar_rad / dtheta).floor() as usize + 1;
    let (mut points, mut starts, mut heights) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..rings {
        let theta = k as f64 * dtheta;
        let (lo, hi) = ((theta - 0.5 * dtheta).max(0.0), theta + 0.5 * dtheta);
        let band = 2.0 * std::f64::consts::PI * r * r * (lo.cos() - hi.cos());
        let n = if k == 0 {
            1
        } else {
            ((2.0 * std::f64::consts::PI * theta.sin() / dtheta).round() as usize).max(6)
        };
        starts.push(points.len());
        heights.push(r * (1.0 - theta.cos()));
        // Stagger alternate rings by half a spacing so points do not line up radially.
        let phase = if k % 2 == 0 { 0.0 } else { std::f64::consts::PI / n as f64 };
        for m in 0..n {
            let phi = phase + 2.0 * std::f64::consts::PI * m as f64 / n as f64;
            let dir = [theta.sin() * phi.cos(), theta.sin() * phi.sin(), -theta.cos()];
            let band_m = (0.5 * r * theta.sin() * dtheta).max(r * (1.0 - (0.5 * dtheta).cos()));
            points.push(DomePoint {
                offset: [r * dir[0], r * dir[1], r + r * dir[2]],
                dir,
                area_m2: band / n as f64,
                band_m,
            });
        }
    }
    starts.push(points.len());
    (points, starts, heights)
}

/// What the dome's sample points and pin stencils depend on: its geometry and pin layout.
type StencilKey = [u64; 4];

fn stencil_key(cfg: &TactipConfig) -> StencilKey {
    [
        cfg.dome_radius_m.to_bits(),
        cfg.contact_spacing_m.to_bits(),
        cfg.contact_max_polar_rad.to_bits(),
        cfg.pins.count() as u64,
    ]
}

/// Pin stencils alive somewhere in the process, by dome geometry.
static STENCILS: SharedCache<StencilKey, [PinStencil]> = SharedCache::new();

fn build_pin_stencils(cfg: &TactipConfig, points: &[DomePoint]) -> Arc<[PinStencil]> {
    let r = cfg.dome_radius_m;
    let l = SKIN_SMOOTHING_M;
    pin_rest_positions(cfg.pins, r)
        .into_iter()
        .map(|rest| {
            let c = [rest[0], rest[1], rest[2] - r];
            let norm = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt().max(1e-12);
            let dir = [c[0] / norm, c[1] / norm, c[2] / norm];
            let mut taps = Vec::new();
            for (i, p) in points.iter().enumerate() {
                let d = [(p.dir[0] - dir[0]) * r, (p.dir[1] - dir[1]) * r, (p.dir[2] - dir[2]) * r];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if d2 < 9.0 * l * l {
                    taps.push((i as u32, (-d2 / (2.0 * l * l)).exp() * p.area_m2, d));
                }
            }
            let total: f64 = taps.iter().map(|t| t.1).sum();
            if total > 0.0 {
                taps.iter_mut().for_each(|t| t.1 /= total);
            }
            // cos of the pin's polar angle: rim pins are held by the skin's clamp.
            let shear_share = (-dir[2]).clamp(0.0, 1.0);
            PinStencil { rest, dir, taps, shear_share }
        })
        .collect()
}
