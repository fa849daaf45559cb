//! Synthesis of one episode's audio from its contact events, per task: the sound model alone,
//! on one core (the simulation that produced the events is done once, outside the timing).
//! The action is the middle of the task's action space, as in the `simulate` bench.
//!
//!     cargo bench --bench sound

use aurl_gym::{Episode, RobotBackend, SAMPLE_RATE, TaskId, trajectory};
use aurl_sim::{SimBackend, SimConfig};
use aurl_sound::SoundModel;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn episode(task: TaskId) -> (SimBackend, Episode) {
    let spec = task.spec();
    let mut backend = SimBackend::new(SimConfig::default());
    let action = spec.action_space.center();
    backend.reset(&spec, 1).unwrap();
    let episode = backend
        .execute(&trajectory(&spec, &action).unwrap())
        .unwrap();
    (backend, episode)
}

fn synthesize(c: &mut Criterion) {
    let mut group = c.benchmark_group("synthesize");
    group.sample_size(20);
    for task in TaskId::ALL {
        let (backend, episode) = episode(task);
        let sound: &SoundModel = backend.sound().unwrap();
        let samples = (task.spec().clip_seconds * f64::from(SAMPLE_RATE)).round() as usize;
        let contacts = episode.contacts.as_ref().unwrap();
        eprintln!(
            "{}: {} impacts, {} sustained contacts, {} channels, modes {:?}",
            task.name(),
            contacts.impacts.len(),
            contacts.sustained.len(),
            sound.channel_names().len(),
            sound.mode_counts()
        );
        group.bench_function(task.name(), |b| {
            b.iter(|| black_box(sound.render(contacts, &episode.joints, samples, 9).unwrap()))
        });
    }
    group.finish();
}

/// How the cost grows: the striking-vertical board struck n times (spread over 3 s, at places
/// along the board), and the same 16 strikes with the board's modes cut at 1-8 kHz.
fn scaling(c: &mut Criterion) {
    use aurl_gym::{ContactEvents, Impact};
    use aurl_sound::SoundParams;
    use aurl_sound::params::StructureKind;
    let task = TaskId::StrikingVertical;
    let (backend, episode) = episode(task);
    let contacts = episode.contacts.as_ref().unwrap();
    let body = |name: &str| contacts.bodies.iter().position(|b| b == name).unwrap() as u16;
    let (board, ball) = (body("vertical_board"), body("ball"));
    let strikes = |n: usize| ContactEvents {
        impacts: (0..n)
            .map(|k| {
                let y = -0.4 + 0.8 * (k as f64 + 0.5) / n as f64;
                Impact {
                    onset: 0.3 + 3.0 * k as f64 / n as f64,
                    body1: board,
                    body2: ball,
                    geom1: 0,
                    geom2: 0,
                    impulse: 0.05,
                    approach_speed: 2.0,
                    peak_force: 0.0,
                    effective_mass: 0.04,
                    position: [0.0; 3],
                    normal: [1.0, 0.0, 0.0],
                    local1: [0.006, y, 0.1],
                    local2: [0.0; 3],
                }
            })
            .collect(),
        sustained: Vec::new(),
        samples: Vec::new(),
        ..contacts.clone()
    };
    let samples = (task.spec().clip_seconds * f64::from(SAMPLE_RATE)).round() as usize;
    let model = backend.model().unwrap();
    let mut group = c.benchmark_group("scaling");
    group.sample_size(10);
    let sound = backend.sound().unwrap();
    for n in [1, 4, 16, 64] {
        let events = strikes(n);
        group.bench_function(format!("{n} strikes, 98 modes"), |b| {
            b.iter(|| black_box(sound.render(&events, &episode.joints, samples, 9).unwrap()))
        });
    }
    let events = strikes(16);
    for max in [1000.0, 2000.0, 4000.0, 8000.0] {
        let mut params: SoundParams = sound.params().clone();
        if let StructureKind::Plate {
            max_frequency_hz, ..
        } = &mut params.task.structures[0].kind
        {
            *max_frequency_hz = max;
        }
        let cut = SoundModel::new(
            &aurl_sim::scene::sound_scene(model),
            params,
            f64::from(SAMPLE_RATE),
        )
        .unwrap();
        let modes = cut.mode_counts()[0].1;
        group.bench_function(format!("16 strikes, modes to {max} Hz ({modes})"), |b| {
            b.iter(|| black_box(cut.render(&events, &episode.joints, samples, 9).unwrap()))
        });
    }
    group.finish();
}

/// Friction noise: the ball dragged over the box top for `seconds` at 0.3 m/s, pressing 0.4 N,
/// along the top's centre line (a nodal line of half its modes) and, for 2 s, off its edge.
fn friction(c: &mut Criterion) {
    use aurl_gym::{ContactEvents, SustainedContact};
    let task = TaskId::StrikingHorizontal;
    let (backend, episode) = episode(task);
    let contacts = episode.contacts.as_ref().unwrap();
    let body = |name: &str| contacts.bodies.iter().position(|b| b == name).unwrap() as u16;
    let samples = (task.spec().clip_seconds * f64::from(SAMPLE_RATE)).round() as usize;
    let sound = backend.sound().unwrap();
    let mut group = c.benchmark_group("friction");
    group.sample_size(10);
    for seconds in [0.5, 1.0, 2.0] {
        let steps = (seconds / contacts.timestep) as usize;
        let track = (0..steps)
            .map(|k| {
                let t = 0.5 + k as f64 * contacts.timestep;
                (t, 0.4, 0.3, [-0.95 + 0.3 * (t - 0.5), -0.1, -0.024])
            })
            .collect();
        let events = ContactEvents {
            impacts: Vec::new(),
            samples: Vec::new(),
            sustained: vec![SustainedContact {
                body1: body("box_top"),
                body2: body("ball"),
                geom1: 0,
                geom2: 0,
                start: 0.5,
                end: 0.5 + seconds,
                track,
            }],
            ..contacts.clone()
        };
        group.bench_function(format!("{seconds} s of dragging"), |b| {
            b.iter(|| black_box(sound.render(&events, &episode.joints, samples, 9).unwrap()))
        });
    }
    group.finish();
}

criterion_group!(benches, synthesize, scaling, friction);
criterion_main!(benches);
