//! The speed work's shortcuts give exactly what they replace.

use env_core::scene::kinematic_step;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d_f64::prelude::*;

/// `kinematic_step` is, bit for bit, where rapier's step moves the end-effector (a kinematic,
/// velocity-based body without collider), over velocities like the servo's and the track's.
#[test]
fn kinematic_step_matches_a_rapier_world_step() {
    let dt = 1.0e-3;
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::ZERO;
    world.integration_parameters.dt = dt;
    let plate = world.insert_body(RigidBodyBuilder::fixed());
    world.insert_collider(ColliderBuilder::cuboid(0.2, 0.2, 0.01).build(), Some(plate));
    let ee = world.insert_body(RigidBodyBuilder::kinematic_velocity_based());
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut p = [-0.15, 0.0, -8.0e-4];
    world.bodies[ee].set_translation(Vector::new(p[0], p[1], p[2]), true);
    for step in 0..5000 {
        // Mostly the track's pattern (a target point over dt), sometimes zero or large.
        let target = [p[0] + rng.random_range(0.0..2.0e-4), p[1], p[2]];
        let vz = if step % 97 == 0 { 0.0 } else { rng.random_range(-0.1..0.1) };
        let v = [(target[0] - p[0]) / dt, (target[1] - p[1]) / dt, vz];
        world.bodies[ee].set_linvel(Vector::new(v[0], v[1], v[2]), true);
        world.step();
        let t = world.bodies[ee].translation();
        p = kinematic_step(p, v, dt, world.integration_parameters.num_solver_iterations);
        assert_eq!(
            [t.x.to_bits(), t.y.to_bits(), t.z.to_bits()],
            p.map(f64::to_bits),
            "step {step}"
        );
    }
}

fn test_plate() -> env_core::plate::Plate {
    let cfg = env_core::config::PlateConfig::default();
    env_core::plate::Plate::generate(&cfg, &mut ChaCha8Rng::seed_from_u64(3)).expect("plate")
}

/// The query through the plate's table of normal lengths returns, bit for bit, what computing
/// each normal where it is asked for gives, along slow and fast walks that stay on a triangle,
/// cross cells and leave the plate; off the plate, the clamped query says so.
#[test]
fn tabled_surface_query_equals_the_direct_one() {
    let plate = test_plate();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut x, mut y) = (-0.149, 0.01);
    let mut off = 0;
    for step in 0..20000 {
        let stride = if step % 3 == 0 { 2.0e-4 } else { 2.0e-5 };
        x += rng.random_range(-0.2..1.0) * stride;
        y += rng.random_range(-1.0..1.0) * stride;
        if x > 0.15 {
            x = -0.149;
        }
        // Now and then a point off the plate, the walk going on where it was.
        let (x, y) = if step % 5000 == 4999 { (0.5, 0.5) } else { (x, y.clamp(-0.05, 0.05)) };
        let bits = |s: Option<env_core::plate::SurfaceSample>| {
            s.map(|s| (s.height_m.to_bits(), s.normal.map(f64::to_bits)))
        };
        let direct = plate.surface_at_direct(x, y);
        assert_eq!(bits(direct), bits(plate.surface_at(x, y)), "step {step} at ({x}, {y})");
        let (on_plate, clamped) = plate.surface_at_clamped(x, y);
        assert_eq!(on_plate, direct.is_some(), "step {step}");
        off += usize::from(!on_plate);
        if on_plate {
            assert_eq!(bits(direct), bits(Some(clamped)), "step {step}");
        }
    }
    assert!((4..100).contains(&off), "{off} steps off the plate: the walk must stay on it");
}

/// `max_height_near` never lies below the surface anywhere in its square (so skipping points
/// above it skips only points that cannot touch), and is tighter than the plate's maximum.
#[test]
fn local_height_bound_holds_and_is_tighter() {
    let plate = test_plate();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut tighter = 0;
    for _ in 0..300 {
        let (cx, cy) = (rng.random_range(-0.16..0.16), rng.random_range(-0.06..0.06));
        let r = rng.random_range(0.0..0.01);
        let bound = plate.max_height_near(cx, cy, r);
        assert!(bound <= plate.max_height_m());
        tighter += usize::from(bound < plate.max_height_m());
        for _ in 0..200 {
            let (x, y) = (cx + rng.random_range(-r..=r), cy + rng.random_range(-r..=r));
            if let Some(s) = plate.surface_at(x, y) {
                assert!(s.height_m <= bound, "({x}, {y}): {} above {bound}", s.height_m);
            }
        }
    }
    assert!(tighter > 250, "the local bound is rarely tighter ({tighter} of 300)");
}

/// `Tactip::tick` (AVX2 and FMA where the CPU has them) gives the bits of the baseline build
/// (`tick_portable`), wrench, contact and pins, on the flat and over the nuts, for both sensors.
#[test]
fn tick_builds_give_the_same_bits() {
    use env_core::config::SceneConfig;
    use env_core::nuts::build_nuts;
    use env_core::plate::Plate;
    use env_core::tactip::Tactip;
    use env_core::trajectory::Trajectory;

    for sensor in ["tactip-v1", "tactip-v2"] {
        let mut cfg = SceneConfig::default().with_sensor(sensor).expect("sensor");
        cfg.trajectory.speed_mm_s = 100.0;
        let dt = cfg.rates.physics_dt();
        let track = Trajectory::new(&cfg.trajectory);
        let plate = Plate::shared(&cfg.plate, 0).expect("plate");
        let nuts = build_nuts(&cfg.nuts);
        let mut fast = Tactip::new(&cfg.tactip, dt);
        let z = -fast.static_flat_depth(3.0);
        let mut prev = track.point_at(0.0);
        fast.reset([prev[0], prev[1], z], &plate, &nuts, 0);
        let mut portable = fast.clone();
        let (mut pins_a, mut pins_b) =
            (vec![[0.0; 3]; fast.num_pins()], vec![[0.0; 3]; fast.num_pins()]);
        let ticks = (track.duration_s() / dt) as usize;
        let mut on_nuts = 0;
        for k in 1..ticks {
            let [x, y] = track.point_at(k as f64 * dt);
            let v = [(x - prev[0]) / dt, (y - prev[1]) / dt, 0.0];
            prev = [x, y];
            // a little up and down, so the skin loads and unloads
            let apex = [x, y, z + 4.0e-4 * (k as f64 * 0.01).sin()];
            let a = fast.tick(apex, v, &plate, &nuts);
            let b = portable.tick_portable(apex, v, &plate, &nuts);
            assert_eq!(a.wrench.map(f64::to_bits), b.wrench.map(f64::to_bits), "{sensor} tick {k}");
            assert_eq!(a.points_in_contact, b.points_in_contact, "{sensor} tick {k}");
            assert_eq!(a.nut_share.to_bits(), b.nut_share.to_bits(), "{sensor} tick {k}");
            on_nuts += usize::from(a.nut_share > 0.0);
            if k % 50 == 0 {
                fast.pin_positions(&mut pins_a);
                portable.pin_positions(&mut pins_b);
                let bits =
                    |p: &[[f64; 3]]| p.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&pins_a), bits(&pins_b), "{sensor} pins at tick {k}");
            }
        }
        assert!(on_nuts > 100, "{sensor}: the track must cross the nuts ({on_nuts} ticks)");
    }
}
