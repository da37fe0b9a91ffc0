//! The M8 nut obstacles: hexagonal prisms as parry convex polyhedra, and their penetration query.
//!
//! Vertical rays give wrong depths at a nut's flank (the dome meets it sideways), and a nut
//! smaller than the dome can sit wholly inside the dome's shell of sample points, where no
//! point projection would find it. So the dome feels a nut along its own radii: a ray from the
//! dome's centre out to each surface point; where it enters the nut before reaching the skin,
//! the skin is indented by the remainder. For a convex polyhedron that ray test is an exact
//! clipping against the parry polyhedron's face planes (~10 ns, against ~1 µs for parry's
//! general GJK ray cast); tests check it and the point projection against parry's own queries.

use rapier3d_f64::parry::query::PointQuery;
use rapier3d_f64::parry::shape::ConvexPolyhedron;
use rapier3d_f64::prelude::*;

use crate::config::NutsConfig;

/// How far a nut's base sits below the plate's mean surface, m (so no gap shows under it).
const NUT_EMBED_M: f64 = 0.5e-3;

/// One nut, in world coordinates (its polyhedron is built in world space: it never moves).
#[derive(Debug, Clone)]
pub struct Nut {
    shape: ConvexPolyhedron,
    aabb_min: [f64; 3],
    aabb_max: [f64; 3],
    /// Outward unit normal and offset (n · x = d on the face) of each face of `shape`.
    planes: Vec<([f64; 3], f64)>,
    centre: [f64; 2],
}

/// Penetration of a point into an obstacle: depth and the obstacle's outward unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Penetration {
    pub depth_m: f64,
    pub normal: [f64; 3],
}

impl Nut {
    pub fn new(centre: [f64; 2], yaw_rad: f64, cfg: &NutsConfig) -> Option<Self> {
        let circumradius_m = cfg.across_flats_m / 3f64.sqrt();
        let mut pts = Vec::with_capacity(12);
        for z in [-NUT_EMBED_M, cfg.height_m] {
            for k in 0..6 {
                let a = yaw_rad + k as f64 * std::f64::consts::FRAC_PI_3;
                pts.push(Vector::new(
                    centre[0] + circumradius_m * a.cos(),
                    centre[1] + circumradius_m * a.sin(),
                    z,
                ));
            }
        }
        let shape = ConvexPolyhedron::from_convex_hull(&pts)?;
        let aabb = shape.local_aabb();
        let (points, adj) = (shape.points(), shape.vertices_adj_to_face());
        let planes = shape
            .faces()
            .iter()
            .map(|f| {
                let v = points[adj[f.first_vertex_or_edge as usize] as usize];
                let n = f.normal;
                ([n.x, n.y, n.z], n.dot(v))
            })
            .collect();
        Some(Self {
            planes,
            shape,
            aabb_min: [aabb.mins.x, aabb.mins.y, aabb.mins.z],
            aabb_max: [aabb.maxs.x, aabb.maxs.y, aabb.maxs.z],
            centre,
        })
    }

    /// A collider for the plate body (the nut is fixed on the plate).
    pub fn collider(&self) -> Collider {
        ColliderBuilder::new(SharedShape::new(self.shape.clone())).build()
    }

    pub fn centre(&self) -> [f64; 2] {
        self.centre
    }

    pub fn top_m(&self) -> f64 {
        self.aabb_max[2]
    }

    /// The nut's footprint bounding box, ([x_min, y_min], [x_max, y_max]), m.
    pub fn xy_box(&self) -> ([f64; 2], [f64; 2]) {
        ([self.aabb_min[0], self.aabb_min[1]], [self.aabb_max[0], self.aabb_max[1]])
    }

    /// Horizontal distance from (x, y) to the nut's footprint bounding box (0 inside it), m.
    #[inline]
    pub fn xy_distance(&self, x: f64, y: f64) -> f64 {
        let dx = (self.aabb_min[0] - x).max(x - self.aabb_max[0]).max(0.0);
        let dy = (self.aabb_min[1] - y).max(y - self.aabb_max[1]).max(0.0);
        dx.hypot(dy)
    }

    /// Depth and outward normal when `p` is inside the nut; `None` otherwise.
    #[inline]
    pub fn penetration(&self, p: [f64; 3]) -> Option<Penetration> {
        if (0..3).any(|k| p[k] < self.aabb_min[k] || p[k] > self.aabb_max[k]) {
            return None;
        }
        let mut best = Penetration { depth_m: f64::INFINITY, normal: [0.0, 0.0, 1.0] };
        for (n, d) in &self.planes {
            let gap = d - (n[0] * p[0] + n[1] * p[1] + n[2] * p[2]);
            if gap <= 0.0 {
                return None;
            }
            if gap < best.depth_m {
                best = Penetration { depth_m: gap, normal: *n };
            }
        }
        Some(best)
    }

    /// Skin indentation along the dome radius from `centre` in unit direction `dir` with skin at
    /// distance `radius`: `radius − t` where the ray first enters the nut at t < radius. The
    /// normal is that of the face the ray enters through (what the rigid face pushes along).
    #[inline]
    pub fn radial_penetration(
        &self,
        centre: [f64; 3],
        dir: [f64; 3],
        radius: f64,
    ) -> Option<Penetration> {
        self.clip_ray(dir, radius, |_, (n, d)| {
            d - (n[0] * centre[0] + n[1] * centre[1] + n[2] * centre[2])
        })
    }

    /// Per face, d − n · centre: the part of `radial_penetration` that depends on the centre
    /// only, written to `out`, so that one tick computes it once for all the dome's rays.
    pub fn ray_offsets(&self, centre: [f64; 3], out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.planes
                .iter()
                .map(|(n, d)| d - (n[0] * centre[0] + n[1] * centre[1] + n[2] * centre[2])),
        );
    }

    /// `radial_penetration` from the centre whose `ray_offsets` are `offsets` (the same numbers).
    #[inline]
    pub fn radial_penetration_from(
        &self,
        offsets: &[f64],
        dir: [f64; 3],
        radius: f64,
    ) -> Option<Penetration> {
        debug_assert_eq!(offsets.len(), self.planes.len());
        self.clip_ray(dir, radius, |k, _| offsets.get(k).copied().unwrap_or(f64::NEG_INFINITY))
    }

    /// Clips the ray against every face plane, `offset(k, face)` giving face k's d − n · centre.
    ///
    /// Without branches: every face is clipped (t_in only grows and t_out only shrinks, so a
    /// miss partway is still a miss at the end, and the entry face is the first with the
    /// largest t either way); most rays miss after a face or two, at a place a branch
    /// predictor cannot learn, and a mispredicted exit costs more than the faces it skips.
    #[inline(always)]
    fn clip_ray(
        &self,
        dir: [f64; 3],
        radius: f64,
        offset: impl Fn(usize, &([f64; 3], f64)) -> f64,
    ) -> Option<Penetration> {
        let (mut t_in, mut t_out) = (f64::NEG_INFINITY, radius);
        let (mut normal, mut parallel_miss) = ([0.0, 0.0, 1.0], false);
        for (k, face) in self.planes.iter().enumerate() {
            let n = &face.0;
            let denom = n[0] * dir[0] + n[1] * dir[1] + n[2] * dir[2];
            let num = offset(k, face);
            let parallel = denom.abs() < 1e-15;
            parallel_miss |= parallel & (num < 0.0);
            let t = num / denom; // not used where parallel (it may be infinite or NaN there)
            let enters = !parallel & (denom < 0.0) & (t > t_in);
            let leaves = !parallel & (denom >= 0.0) & (t < t_out);
            t_in = if enters { t } else { t_in };
            normal = if enters { *n } else { normal };
            t_out = if leaves { t } else { t_out };
        }
        if parallel_miss || t_in > t_out || t_in >= radius {
            return None;
        }
        Some(Penetration { depth_m: radius - t_in.max(0.0), normal })
    }

    /// Whether the segment's xy bounding box from `a` to `b` overlaps the nut's footprint box.
    #[inline]
    pub fn segment_near(&self, a: [f64; 3], b: [f64; 3]) -> bool {
        a[0].max(b[0]) >= self.aabb_min[0]
            && a[0].min(b[0]) <= self.aabb_max[0]
            && a[1].max(b[1]) >= self.aabb_min[1]
            && a[1].min(b[1]) <= self.aabb_max[1]
            && a[2].min(b[2]) <= self.aabb_max[2]
    }

    /// The radial query through parry's general ray cast (the reference for tests).
    pub fn radial_penetration_parry(
        &self,
        centre: [f64; 3],
        dir: [f64; 3],
        radius: f64,
    ) -> Option<Penetration> {
        use rapier3d_f64::parry::query::{Ray, RayCast};
        let ray = Ray::new(
            Vector::new(centre[0], centre[1], centre[2]),
            Vector::new(dir[0], dir[1], dir[2]),
        );
        let hit = self.shape.cast_local_ray_and_get_normal(&ray, radius, true)?;
        if hit.time_of_impact >= radius {
            return None;
        }
        let n = hit.normal;
        Some(Penetration { depth_m: radius - hit.time_of_impact, normal: [n.x, n.y, n.z] })
    }

    /// The same query through parry's general point projection (the reference for tests).
    pub fn penetration_parry(&self, p: [f64; 3]) -> Option<Penetration> {
        let pt = Vector::new(p[0], p[1], p[2]);
        let proj = self.shape.project_local_point(pt, false);
        if !proj.is_inside {
            return None;
        }
        let d = proj.point - pt;
        let depth = d.length();
        if depth <= 0.0 {
            return None;
        }
        Some(Penetration { depth_m: depth, normal: [d.x / depth, d.y / depth, d.z / depth] })
    }
}

/// Builds every configured nut.
pub fn build_nuts(cfg: &NutsConfig) -> Vec<Nut> {
    cfg.nuts.iter().filter_map(|n| Nut::new(n.position_m, n.yaw_rad, cfg)).collect()
}
