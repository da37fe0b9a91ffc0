//! The fast geometric queries agree with parry's general ones on the same colliders.

use env_core::config::{NutsConfig, PlateConfig};
use env_core::nuts::{build_nuts, Penetration};
use env_core::plate::Plate;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d_f64::parry::query::{Ray, RayCast};
use rapier3d_f64::prelude::*;

/// Checks that the fast query `fast` agrees with parry's `slow` (depths to 1e-9 m, and normals
/// with `check_normal`; points within 1e-9 m of the surface may be classed either way).
/// Returns whether both found a penetration.
fn agree(
    fast: Option<Penetration>,
    slow: Option<Penetration>,
    check_normal: bool,
    at: &str,
) -> bool {
    match (fast, slow) {
        (Some(a), Some(b)) => {
            assert!((a.depth_m - b.depth_m).abs() < 1e-9, "depth {a:?} vs {b:?} at {at}");
            let dot: f64 = (0..3).map(|k| a.normal[k] * b.normal[k]).sum();
            assert!(
                !check_normal || dot > 0.999 || a.depth_m < 1e-6,
                "normals {:?} vs {:?} at {at}",
                a.normal,
                b.normal
            );
            true
        }
        (None, None) => false,
        (a, b) => {
            let d = a.or(b).map_or(0.0, |x| x.depth_m);
            assert!(d < 1e-9, "mismatch at {at}: fast {a:?} parry {b:?}");
            false
        }
    }
}

#[test]
fn nut_plane_projection_matches_parry() {
    let nuts = build_nuts(&NutsConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut inside = 0;
    for nut in &nuts {
        let c = nut.centre();
        for _ in 0..20_000 {
            let p = [
                c[0] + rng.random_range(-0.009..0.009),
                c[1] + rng.random_range(-0.009..0.009),
                rng.random_range(-0.002..0.008),
            ];
            let fast = nut.penetration(p);
            let slow = nut.penetration_parry(p);
            inside += usize::from(agree(fast, slow, false, &format!("{p:?}")));
        }
    }
    assert!(inside > 10_000, "only {inside} samples fell inside a nut");
}

#[test]
fn plate_surface_matches_parry_ray_casts() {
    let cfg = PlateConfig::default();
    let plate = Plate::generate(&cfg, &mut ChaCha8Rng::seed_from_u64(1)).expect("plate");
    let collider = plate.collider();
    let pose = collider.position();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for _ in 0..5_000 {
        let (x, y) = (rng.random_range(-0.19..0.19), rng.random_range(-0.07..0.07));
        let s = plate.surface_at(x, y).expect("on the plate");
        // Slightly tilted ray: an exactly vertical one can stall on cell boundaries in parry.
        let ray = Ray::new(Vector::new(x, y, 0.01), Vector::new(1e-4, 0.0, -1.0).normalize());
        let toi = plate.shape().cast_ray(pose, &ray, 1.0, true).expect("ray hits the plate");
        let hit = ray.point_at(toi);
        let s_hit = plate.surface_at(hit.x, hit.y).expect("on the plate");
        assert!(
            (s_hit.height_m - hit.z).abs() < 1e-10,
            "surface {} vs ray {} at ({x}, {y})",
            s_hit.height_m,
            hit.z
        );
        assert!(s.normal[2] > 0.9);
    }
}

#[test]
fn nut_radial_ray_matches_parry() {
    let nuts = build_nuts(&NutsConfig::default());
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let r = 0.02;
    let mut hits = 0;
    for nut in &nuts {
        let c0 = nut.centre();
        for _ in 0..20_000 {
            let centre = [
                c0[0] + rng.random_range(-0.02..0.02),
                c0[1] + rng.random_range(-0.01..0.01),
                rng.random_range(0.012..0.026),
            ];
            let (th, ph): (f64, f64) =
                (rng.random_range(0.0..1.1), rng.random_range(0.0..std::f64::consts::TAU));
            let dir = [th.sin() * ph.cos(), th.sin() * ph.sin(), -th.cos()];
            let fast = nut.radial_penetration(centre, dir, r);
            let slow = nut.radial_penetration_parry(centre, dir, r);
            hits += usize::from(agree(fast, slow, true, &format!("{centre:?} along {dir:?}")));
        }
    }
    assert!(hits > 2_000, "only {hits} rays hit a nut");
}
