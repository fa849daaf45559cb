//! One simulated episode per task, at the middle of its action space (reset with settling, then the 4 s recording with contact
//! extraction), on one core, on MuJoCo (`episode/`) and on rapier (`episode-rapier/`). Goal for
//! MuJoCo: at least 60 times faster than real time (under 67 ms).
//!
//! Run: `cargo bench --bench simulate`.

use aurl_gym::{RobotBackend, TaskId, trajectory};
use aurl_sim::{SimBackend, SimConfig};
use aurl_sim_rapier::{RapierBackend, RapierConfig};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn episodes(c: &mut Criterion) {
    bench_engine(c, "episode", || {
        SimBackend::new(SimConfig {
            keep_contact_samples: false,
            ..SimConfig::default()
        })
    });
    bench_engine(c, "episode-rapier", || {
        RapierBackend::new(RapierConfig {
            keep_contact_samples: false,
            ..RapierConfig::default()
        })
    });
}

fn bench_engine<B: RobotBackend>(c: &mut Criterion, name: &str, make: impl Fn() -> B)
where
    B::Error: std::fmt::Debug,
{
    let mut group = c.benchmark_group(name);
    group.sample_size(20);
    for task in TaskId::ALL {
        let spec = task.spec();
        let t = trajectory(&spec, &spec.action_space.center()).unwrap();
        let mut backend = make();
        backend.reset(&spec, 0).unwrap();
        let mut seed = 0;
        group.bench_function(task.name(), |b| {
            b.iter(|| {
                seed += 1;
                backend.reset(&spec, seed).unwrap();
                black_box(backend.execute(&t).unwrap())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, episodes);
criterion_main!(benches);
