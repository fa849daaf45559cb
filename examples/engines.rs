//! MuJoCo against rapier, the same random actions with the same seeds on both engines: per
//! task, episodes per second on each; first-strike times, strike counts, impact speeds and
//! impulses on each side with their paired differences; and the paper's normalised distance
//! between the two engines' sounds of one action and seed, on the scale of MuJoCo's repeats
//! (a repeat scores 0 on average, one repeat spread is 1).
//!
//!     cargo run --release --example engines -- [ACTIONS] [REPEATS] [TASK...]
//!
//! The README's engine table comes from this example.

use aurl_gym::Assets;
use aurl_gym::{Episode, Impact, RobotBackend, TaskId, TaskSpec, trajectory};
use aurl_learn::similarity::{RepeatStats, audio_distance};
use aurl_sim::{SimBackend, SimConfig};
use aurl_sim_rapier::{RapierBackend, RapierConfig};
use aurl_sound::StrikeBodies;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

fn run<B: RobotBackend>(
    backend: &mut B,
    spec: &TaskSpec,
    action: &[f64],
    seed: u64,
) -> (Episode, f64) {
    let start = Instant::now();
    backend
        .reset(spec, seed)
        .unwrap_or_else(|e| panic!("{} reset: {e}", backend.name()));
    let episode = backend
        .execute(&trajectory(spec, action).expect("a valid action"))
        .unwrap_or_else(|e| panic!("{} {action:?} seed {seed}: {e}", backend.name()));
    (episode, start.elapsed().as_secs_f64())
}

fn strikes(strike_bodies: &StrikeBodies, e: &Episode) -> Vec<Impact> {
    e.contacts
        .as_ref()
        .expect("simulated")
        .strikes(|b| strike_bodies.contains(b))
        .copied()
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// What one engine made of one action and seed.
struct Side {
    first: Option<f64>,
    count: usize,
    speed: f64,
    impulse: f64,
}

fn side(strike_bodies: &StrikeBodies, e: &Episode) -> Side {
    let s = strikes(strike_bodies, e);
    Side {
        first: s.first().map(|i| i.onset),
        count: s.len(),
        speed: median(s.iter().map(|i| i.approach_speed).collect()),
        impulse: median(s.iter().map(|i| i.impulse).collect()),
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let actions: usize = args.next().map_or(20, |a| a.parse().expect("ACTIONS"));
    let repeats: u64 = args.next().map_or(3, |a| a.parse().expect("REPEATS"));
    let tasks: Vec<TaskId> = {
        let named: Vec<TaskId> = args.map(|t| t.parse().expect("a task")).collect();
        if named.is_empty() {
            TaskId::ALL.to_vec()
        } else {
            named
        }
    };
    let mut mujoco = SimBackend::new(SimConfig {
        keep_contact_samples: false,
        ..SimConfig::default()
    });
    let mut rapier = RapierBackend::new(RapierConfig {
        keep_contact_samples: false,
        ..RapierConfig::default()
    });
    println!("{actions} random actions x {repeats} seeds per task, the same on both engines");
    println!(
        "| task | episodes/s MuJoCo | rapier | first strike s (M / r, median abs diff) | strikes (M / r) | approach m/s (M / r) | impulse mN s (M / r) | silent (M / r) | cross-engine distance (repeats' scale) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for task in tasks {
        let spec = task.spec();
        let strike_bodies =
            StrikeBodies::of(&Assets::Embedded, task).expect("the sound files parse");
        let mut rng = ChaCha8Rng::seed_from_u64(7000 + task as u64);
        let (mut t_m, mut t_r) = (0.0, 0.0);
        let mut sides = Vec::new();
        let mut groups = Vec::new();
        let mut cross = Vec::new();
        for _ in 0..actions {
            let action = spec.sample_action(&mut rng);
            let mut group = Vec::new();
            for seed in 0..repeats {
                let (m, dm) = run(&mut mujoco, &spec, &action, seed);
                let (r, dr) = run(&mut rapier, &spec, &action, seed);
                t_m += dm;
                t_r += dr;
                sides.push((side(&strike_bodies, &m), side(&strike_bodies, &r)));
                let (am, ar) = (m.audio.expect("sound"), r.audio.expect("sound"));
                cross.push(audio_distance(&am, &ar, &spec).expect("comparable clips"));
                group.push(am);
            }
            groups.push(group);
        }
        let refs: Vec<Vec<&aurl_gym::Audio>> = groups.iter().map(|g| g.iter().collect()).collect();
        let stats = RepeatStats::of(&refs, &spec).expect("repeats differ");
        let n = sides.len() as f64;
        let cross_norm: Vec<f64> = cross.iter().map(|d| stats.normalise(*d)).collect();
        let mean = cross_norm.iter().sum::<f64>() / cross_norm.len() as f64;
        let first_m = median(sides.iter().filter_map(|(m, _)| m.first).collect());
        let first_r = median(sides.iter().filter_map(|(_, r)| r.first).collect());
        let first_diff = median(
            sides
                .iter()
                .filter_map(|(m, r)| Some((m.first? - r.first?).abs()))
                .collect(),
        );
        let count = |f: &dyn Fn(&(Side, Side)) -> usize| {
            median(sides.iter().map(|s| f(s) as f64).collect())
        };
        let silent = |f: &dyn Fn(&(Side, Side)) -> bool| sides.iter().filter(|s| f(s)).count();
        println!(
            "| {} | {:.2} | {:.2} | {:.3} / {:.3}, {:.3} | {} / {} | {:.2} / {:.2} | {:.1} / {:.1} | {} / {} | {:.2} |",
            spec.name,
            n / t_m,
            n / t_r,
            first_m,
            first_r,
            first_diff,
            count(&|s| s.0.count),
            count(&|s| s.1.count),
            median(sides.iter().map(|s| s.0.speed).collect()),
            median(sides.iter().map(|s| s.1.speed).collect()),
            1e3 * median(sides.iter().map(|s| s.0.impulse).collect()),
            1e3 * median(sides.iter().map(|s| s.1.impulse).collect()),
            silent(&|s| s.0.count == 0),
            silent(&|s| s.1.count == 0),
            mean,
        );
    }
}
