//! Control-step cost of one scene (physics + contact, with and without the camera), and
//! VecEnv throughput at N = 1, 8, 64 on all cores.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use env_core::{ActionMode, ForceSource, Scene, SceneConfig, StepRows, TaskConfig, VecEnv};

fn control_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("control_step");
    for (name, render, nuts) in [
        ("flat_no_camera", false, false),
        ("nut_track_no_camera", false, true),
        ("nut_track_with_camera", true, true),
    ] {
        let mut cfg = SceneConfig::default();
        cfg.trajectory.speed_mm_s = 50.0;
        if !nuts {
            cfg.nuts.nuts.clear();
        }
        let mut s = Scene::new(cfg).expect("scene");
        s.set_render_camera(render);
        s.reset(0, 2.0).expect("reset");
        // Lap the whole track: the cost at the nuts is part of the average.
        g.bench_function(name, |b| {
            b.iter(|| {
                let o = s.step(0.0).expect("step");
                if o.track_done {
                    s.reset(0, 2.0).expect("reset");
                }
                o.wrench_true[2]
            })
        });
    }
    g.finish();
}

fn vec_env(c: &mut Criterion) {
    let mut g = c.benchmark_group("vec_env_step");
    for n in [1usize, 8, 64] {
        let mut cfg = SceneConfig::default();
        cfg.trajectory.speed_mm_s = 50.0;
        let mut v =
            VecEnv::new(n, cfg, TaskConfig::default(), ForceSource::Ft, ActionMode::Residual, 0)
                .expect("vec");
        for i in 0..n {
            v.reset_one(i, i as u64).expect("reset");
        }
        let mut rows = StepRows::new(n).expect("rows");
        let actions = vec![0.0; n];
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                v.step(&actions, &mut rows).expect("step");
                for i in 0..n {
                    if rows.terminated[i] || rows.truncated[i] {
                        v.reset_one(i, i as u64).expect("reset");
                    }
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, control_step, vec_env);
criterion_main!(benches);
